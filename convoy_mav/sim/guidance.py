"""L1 lateral guidance, as ArduPlane's AP_L1_Control does it, in the local ENU frame (pure).

Re-derived from the published algorithm (Park, Deyst & How, AIAA 2004-4900) and checked against
ArduPilot's ``libraries/AP_L1_Control/AP_L1_Control.cpp`` (update_waypoint, update_loiter,
loiter_radius). Returned lateral accelerations are positive to the right (clockwise), the
autopilot's roll sign. Inputs are ENU metres and m/s; the velocity is the *ground* velocity, as
ArduPlane uses ``ahrs.groundspeed_vector()``.

Differences from the C++: no cross-track integrator (XTRACK_I; it only removes trim-induced
offsets, which this model has none of) and no indecision latch (``_prevent_indecision``).
"""

from __future__ import annotations

import math

from convoy_mav.planner.l1 import l1_distance_m, settled_radius_m
from convoy_mav.planner.l1 import l1_loiter  # noqa: F401  (re-exported: the loiter law lives with the planner)
from convoy_mav.sim.kinematics import G_MPS2, eas2tas_isa

_HALF_PI = 0.5 * math.pi


def l1_waypoint(east_m: float, north_m: float, vel_east_mps: float, vel_north_mps: float,
                a_east_m: float, a_north_m: float, b_east_m: float, b_north_m: float,
                period_s: float, damping: float) -> float:
    """Lateral acceleration (m/s^2, + right) to track the line A -> B (update_waypoint)."""
    vx, vy = vel_east_mps, vel_north_mps
    gs = math.hypot(vx, vy)
    if gs < 0.1:
        gs = 0.1
    k_l1 = 4.0 * damping * damping
    l1 = l1_distance_m(period_s, damping, gs)
    abx, aby = b_east_m - a_east_m, b_north_m - a_north_m
    ab_len = math.hypot(abx, aby)
    if ab_len < 1e-6:
        abx, aby = b_east_m - east_m, b_north_m - north_m
        ab_len_now = math.hypot(abx, aby)
        if ab_len_now < 1e-6:
            abx, aby, ab_len_now = vx, vy, gs
        abx, aby = abx / ab_len_now, aby / ab_len_now
    else:
        abx, aby = abx / ab_len, aby / ab_len
    ax, ay = east_m - a_east_m, north_m - a_north_m
    # NED cross products are the negated ENU ones; "+ right" in NED is "- counter-clockwise" here.
    crosstrack = -(ax * aby - ay * abx)           # + when the aircraft is left of the track
    wp_a_dist = math.hypot(ax, ay)
    along = ax * abx + ay * aby
    if wp_a_dist > l1 and along / max(wp_a_dist, 1.0) < -0.7071:
        ux, uy = -ax / wp_a_dist, -ay / wp_a_dist            # fly to A
        nu = math.atan2(-(vx * uy - vy * ux), vx * ux + vy * uy)
    elif along > ab_len + gs * 3.0:
        bx, by = east_m - b_east_m, north_m - b_north_m      # passed B by 3 s: fly to B
        d = math.hypot(bx, by)
        ux, uy = -bx / d, -by / d
        nu = math.atan2(-(vx * uy - vy * ux), vx * ux + vy * uy)
    else:
        nu2 = math.atan2(-(vx * aby - vy * abx), vx * abx + vy * aby)
        s1 = crosstrack / max(l1, 0.1)
        if s1 > 0.7071:
            s1 = 0.7071
        elif s1 < -0.7071:
            s1 = -0.7071
        nu = math.asin(s1) + nu2
    if nu > _HALF_PI:
        nu = _HALF_PI
    elif nu < -_HALF_PI:
        nu = -_HALF_PI
    return k_l1 * gs * gs / l1 * math.sin(nu)


def ardupilot_loiter_radius_m(radius_m: float, *, baro_alt_amsl_m: float,
                              loiter_bank_limit_deg: float = 0.0,
                              target_airspeed_mps: float = 0.0) -> float:
    """ArduPlane ``loiter_radius()``: the radius L1 actually aims at.

    With NAVL1_LIM_BANK = 0 (the default) it is r * EAS2TAS^2, EAS2TAS from the standard
    atmosphere at the altitude the barometer believes it is at (relative altitude plus the field
    elevation it knows; 0 if it armed before it learnt one). Otherwise
    max(r, V^2/(g tan(LIM_BANK)) * EAS2TAS^2), or the straight scaling if that sea-level radius
    already exceeds r.
    """
    r = abs(radius_m)
    k2 = eas2tas_isa(baro_alt_amsl_m) ** 2
    bank = min(max(loiter_bank_limit_deg, 0.0), 89.0)
    if bank == 0.0 or target_airspeed_mps == 0.0:
        return r * k2
    sea_level_radius = target_airspeed_mps ** 2 / (G_MPS2 * math.tan(math.radians(bank)))
    if sea_level_radius > r:
        return r * k2
    return max(sea_level_radius * k2, r)


def roll_for_lateral_accel_rad(lat_acc_mps2: float, limit_rad: float) -> float:
    """Bank angle that produces a lateral acceleration in a level turn, clipped to the limit."""
    roll = math.atan(lat_acc_mps2 / G_MPS2)
    if roll > limit_rad:
        return limit_rad
    if roll < -limit_rad:
        return -limit_rad
    return roll


def steady_loiter_radius_m(aim_radius_m: float, groundspeed_mps: float, *, period_s: float,
                           turn_efficiency: float, roll_limit_deg: float = 90.0) -> float:
    """Radius at which the L1 circle law settles in calm air (planner.l1.settled_radius_m), or,
    if that needs more bank than the roll limit, the circle the limit sets: V^2 / (k g tan(limit))."""
    v2 = groundspeed_mps ** 2
    r = settled_radius_m(aim_radius_m, groundspeed_mps, period_s=period_s, turn_efficiency=turn_efficiency)
    if roll_limit_deg < 90.0:
        r = max(r, v2 / (turn_efficiency * G_MPS2 * math.tan(math.radians(roll_limit_deg))))
    return r
