"""ArduPlane's L1 circle law (AP_L1_Control::update_loiter) and the circle it settles on in a
steady wind. Pure maths (no I/O): ENU metres, m/s, seconds; lateral accelerations + right
(clockwise), the autopilot's roll sign; directions +1 clockwise, -1 counter-clockwise.

The fake vehicles (sim.guidance, sim.aircraft) fly this law; the planner integrates it to know
where an ArduPlane loiter really lies in wind (`settled_circle`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from convoy_mav.planner.physics import G_MPS2

_INV_PI = 1.0 / math.pi
_HALF_PI = 0.5 * math.pi


def l1_distance_m(period_s: float, damping: float, groundspeed_mps: float) -> float:
    """L1 = (1/pi) * damping * period * V_g."""
    return _INV_PI * damping * period_s * groundspeed_mps


def l1_loiter(east_m: float, north_m: float, vel_east_mps: float, vel_north_mps: float,
              center_east_m: float, center_north_m: float, radius_m: float, direction: int,
              period_s: float, damping: float) -> tuple[float, bool]:
    """Lateral acceleration (m/s^2, + right) to capture and hold a circle (update_loiter).

    ``radius_m`` is the radius the controller aims at (already scaled by ``loiter_radius``);
    ``direction`` is +1 clockwise, -1 counter-clockwise. Returns (lat_acc, on_circle): on_circle
    is ArduPlane's reached_loiter_target (the circle law, not the capture law, is in charge).
    """
    vx, vy = vel_east_mps, vel_north_mps
    gs = math.hypot(vx, vy)
    if gs < 1.0:
        gs = 1.0
    omega = 2.0 * math.pi / period_s
    kx = omega * omega                 # PD gains of the circle law
    kv = 2.0 * damping * omega
    k_l1 = 4.0 * damping * damping     # capture law gain
    l1 = l1_distance_m(period_s, damping, gs)
    ax, ay = east_m - center_east_m, north_m - center_north_m
    dist = math.hypot(ax, ay)
    if dist > 0.1:
        ux, uy = ax / dist, ay / dist
    else:
        ux, uy = vx / gs, vy / gs
    xtrack_vel_cap = -(ux * vy - uy * vx)      # tangential ground speed, + clockwise
    ltrack_vel_cap = -(vx * ux + vy * uy)      # radial speed, + inbound
    nu = math.atan2(xtrack_vel_cap, ltrack_vel_cap)
    if nu > _HALF_PI:
        nu = _HALF_PI
    elif nu < -_HALF_PI:
        nu = -_HALF_PI
    acc_cap = k_l1 * gs * gs / l1 * math.sin(nu)

    xtrack_vel_circ = -ltrack_vel_cap          # radial outbound speed
    xtrack_err_circ = dist - radius_m          # + outside the circle
    acc_pd = xtrack_err_circ * kx + xtrack_vel_circ * kv
    vel_tangent = xtrack_vel_cap * direction
    if ltrack_vel_cap < 0.0 and vel_tangent < 0.0:
        acc_pd = max(acc_pd, 0.0)              # flying the wrong way: do not turn the wrong way
    acc_ctr = vel_tangent * vel_tangent / max(0.5 * radius_m, radius_m + xtrack_err_circ)
    acc_circ = direction * (acc_pd + acc_ctr)
    if xtrack_err_circ > 0.0 and direction * acc_cap < direction * acc_circ:
        return acc_cap, False
    return acc_circ, True


def settled_radius_m(aim_m: float, speed_mps: float, *, period_s: float, turn_efficiency: float) -> float:
    """Radius (m) at which the circle law settles in calm air when each unit of demanded lateral
    acceleration yields only `turn_efficiency` of it in the air: in steady state
    k (Kx e + V^2/r) = V^2/r with e = r - R and Kx = (2 pi / period)^2, so
    Kx r^2 - Kx R r - V^2 (1/k - 1) = 0, whose positive root this is."""
    c = _settle_c(speed_mps, period_s, turn_efficiency)
    return 0.5 * (aim_m + math.sqrt(aim_m * aim_m + 4.0 * c))


def aim_for_settled_m(radius_m: float, speed_mps: float, *, period_s: float, turn_efficiency: float) -> float:
    """The aim (m) whose settled circle is `radius_m`: the inverse of settled_radius_m, R = r - c/r."""
    return radius_m - _settle_c(speed_mps, period_s, turn_efficiency) / radius_m


def _settle_c(speed_mps: float, period_s: float, turn_efficiency: float) -> float:
    return speed_mps ** 2 * (1.0 / turn_efficiency - 1.0) / (2.0 * math.pi / period_s) ** 2


def roll_step(bank_rad: float, cmd_rad: float, dt_s: float, tau_s: float, max_rate_dps: float) -> float:
    """The bank after dt_s following its command with a first-order lag tau_s (RLL2SRV_TCONST),
    at most max_rate_dps per second (RLL2SRV_RMAX; 0: no limit), never past the command: the
    one roll law of the fake vehicles (sim.kinematics) and the planner's own integrations."""
    d = (cmd_rad - bank_rad) * min(1.0, dt_s / tau_s) if tau_s > 0.0 else cmd_rad - bank_rad
    if max_rate_dps > 0.0:
        step = math.radians(max_rate_dps) * dt_s
        d = max(-step, min(step, d))
    return bank_rad + d


@dataclass(frozen=True)
class SettledCircle:
    """The circle L1 settles on, fitted over its settled laps: the centre's offset from the
    commanded centre, along the wind (downwind +) and across it (left of the downwind direction
    +), and the radius (metres)."""

    along_m: float
    across_m: float
    radius_m: float


@lru_cache(maxsize=4096)
def settled_circle(aim_m: float, tas_mps: float, wind_mps: float, direction: int, *,
                   period_s: float, damping: float, turn_efficiency: float, roll_tau_s: float,
                   roll_limit_deg: float, max_roll_rate_dps: float = 90.0,
                   dt_s: float = 0.05, laps: int = 6) -> SettledCircle:
    """The circle an aircraft flying `update_loiter` about (0, 0) at `aim_m` settles on.

    The airframe is the fake vehicles' (sim.kinematics): bank follows atan(a / g), limited to
    roll_limit_deg, with a first-order lag roll_tau_s (RLL2SRV_TCONST) and a roll-rate limit;
    the air heading turns at turn_efficiency * g tan(bank) / V. Wind blows along +x. Integrated at
    dt_s from a point on the aimed circle for `laps` laps; the second half is fitted (least
    squares).

    Why the centre moves in wind: an airframe turning with only k of the demanded acceleration
    settles outside the aim by e = V_g^2 (1/k - 1) / (Kx r) (planner.loiter), which grows with the
    groundspeed squared. Round the lap the aircraft flies downwind on one side and upwind on the
    other, so the circle bulges out on the downwind side: its centre moves by about e * 2 W / V,
    across the wind (to the right of downwind for a counter-clockwise circle), a little along it
    from the roll lag. With k = 1 it stays put. SITL's plane (k 0.73 at 22.2 m/s, NAVL1_PERIOD 15,
    RLL2SRV_TCONST 0.25) on a 176 m aim in 6 m/s: 3.1 m; ArduPilot SITL flew 3.3 m (lab,
    field0-slack2-wind6); NAVL1_PERIOD 17: 4.0 m.
    """
    V = max(tas_mps, 1.0)
    lim = math.radians(roll_limit_deg)
    x, y = aim_m, 0.0
    psi = -_HALF_PI * direction            # tangent at (aim, 0): CCW heads +y, CW -y
    bank = 0.0
    n = int(laps * 2.0 * math.pi * aim_m / V / dt_s)
    pts = []
    for i in range(n):
        vx, vy = V * math.cos(psi) + wind_mps, V * math.sin(psi)
        a, _ = l1_loiter(x, y, vx, vy, 0.0, 0.0, aim_m, direction, period_s, damping)
        cmd = max(-lim, min(lim, math.atan(a / G_MPS2)))
        bank = roll_step(bank, cmd, dt_s, roll_tau_s, max_roll_rate_dps)
        dpsi = -turn_efficiency * G_MPS2 * math.tan(bank) / V * dt_s
        pm = psi + 0.5 * dpsi
        psi += dpsi
        x += (V * math.cos(pm) + wind_mps) * dt_s
        y += V * math.sin(pm) * dt_s
        if 2 * i >= n:
            pts.append((x, y))
    p = np.asarray(pts)
    # least squares for x^2 + y^2 = 2 a x + 2 b y + c: centre (a, b), radius sqrt(c + a^2 + b^2)
    (a, b, c), *_ = np.linalg.lstsq(np.c_[2.0 * p, np.ones(len(p))], (p * p).sum(axis=1), rcond=None)
    return SettledCircle(along_m=float(a), across_m=float(b), radius_m=math.sqrt(max(float(c + a * a + b * b), 0.0)))
