"""Each aircraft's flight from mission start to its protection circle, timed with the geometry it flies.

This is the dialect-free half of mission building (pure, no I/O). For aircraft i the path is

    launch L --(takeoff/climb, straight)--> A --(staging circle S_i, k laps)--> E --(leg, straight)--> J
         --> protection circle (loiter unlimited)

- J_i is where aircraft i joins its protection circle: the point its plan slot occupies at the
  common join time t_J (the slot's phase carried forward with the wind-aware circle timing), so
  joining there puts it exactly on its schedule: first entry into the convoy disk at
  T_entry + i*lap/N (section IV).
- The leg E->J lies on the circle's tangent at J, so the join is tangential.
- The staging circle S_i (radius R_s, same turn direction) touches that tangent line at E, a
  distance leg_m behind J. The aircraft arrives on S_i tangentially at A (the line L->A is the
  tangent from the launch point), circles, and leaves at E heading straight for J.
- The staging hold is exact on both autopilots because its END is geometric, not a clock:
  ArduPlane leaves LOITER_TURNS after k turns only once its course points at the next waypoint
  (verify_loiter_heading), i.e. at E; PX4 leaves LOITER_TIME with heading_required=1 and
  xtrack=1 on the tangent toward the next waypoint, i.e. at E. The continuous part of the delay
  is taken up by the leg length leg_m (solved numerically), the whole laps by k. The timer or
  turn counter only has to expire somewhere in the half lap before E, so it is robust to where
  exactly the autopilot decides the circle was "reached" (within +-half a staging lap).

Times are integrated along the same geometry in the plan's wind: straight legs at the groundspeed
for their course, circles with `planner.wind.CircleTrack` (the planner's own timing).

Error bound. The hold itself adds only the ArduPlane exit window (course within 10 deg of the
bearing to J: leaving up to 10 deg before E shortens the path by R_s*(a - sin a) + ..., about
0.01 s for R_s = 114 m; `Flight.exit_error_bound_s`). What the hold cannot remove is error made
before it (takeoff run and climb, the capture of the staging circle), since the exit is tied to
the arrival. Flown by the project's simulated ArduPlane/PX4 at the field elevation (L1
guidance, each autopilot's exit rules, SITL-like air at 30 degC planned for with
options_from_plan(air_temp_c=30); sitl_tests/missions/test_timeline.py), first entries came
2.0..2.6 s after this timeline in still air (-0.1..+1.3 s in 7 m/s wind) with the spacing within
0.10..0.36 s of lap/N (1.2 s in wind); with timed releases (form b) 3.8..5.9 s late, spacing
within 0.3..0.6 s (2.6 s in wind: the release meets an aircraft that is off E by its arrival
error). The common offset comes from the takeoff model (the simulated climb is faster) and
ArduPlane's ~2 m of loiter tracking offset; the phase keeper absorbs it after joining.
Both autopilots fly the commanded (equivalent) airspeed as true airspeed, EAS2TAS times faster
at altitude, and ArduPlane widens every loiter by EAS2TAS^2 (AP_L1_Control loiter_radius()): the
timeline flies those (Options.eas2tas, Options.radius_scale; build.options_from_plan sets them
from ISA at the flight altitude). The lap grows or shrinks equally for every aircraft on a
shared circle, so the spacing stays lap/N; the planner's radius tolerance covers the coverage
side. ArduPlane's few metres of extra tracking offset (measured) are not modelled.

Launch heading. ArduPlane climbs out on the heading it is launched on (NAV_TAKEOFF's position is
ignored), so the layout above holds only if every aircraft is lined up on its own
Flight.takeoff_heading_deg. Launched otherwise, an aircraft flies a different first leg: flown by
the simulated ArduPlane from a north-facing launch (the fake vehicles' default), the default
scenario's uav6 (planned 85 deg) came 7 s late against the others, uav5 (54 deg) 1 s. With
Options.launch_heading_deg (one heading for all: a runway or catapult) the timeline flies that
instead (_climbout): the climb-out straight on the heading, then the L1 capture of the line to A
(line_capture), and the builder prefers joins whose first leg turns little (build.py); flown the
same way the relative entry errors were within 0.7 s.

Shared departure (ArduPlane, with a launch heading; Options.departure_m, build.py). Turning where
the take-off completes left each aircraft's path before the hold its own in what the timeline
cannot know well: the drift of ArduPlane's heading-hold take-off in wind, the climb that
ArduPlane spreads over the leg to A (its altitude slope, altitude.cpp setup_alt_slope), and the
wind near the ground (ArduPilot SITL's SIM_WIND_T default: the square-root profile below 60 m),
all projected onto a different course per aircraft. On ArduPilot SITL in 6 m/s wind the first
entries relative to the fleet spread over 2.1 s that way (half of it in the fake vehicles), for a
2 % cell's 0.23 s of handoff slack. So every ArduPlane first flies the same leg: on the launch
heading to a departure waypoint W, departure_m beyond the take-off point, at its transit
altitude, whose 1 m acceptance radius (NAV_WAYPOINT p2) makes ArduPlane switch legs at W's finish
line rather than WP_RADIUS-scaled-by-turn-angle before it; only then does each turn onto its line
to A, from on a tracked line with that line's ground course (line_capture, with the autopilot's
roll limit, Options.launch_turn_roll_deg). What differs per aircraft is that one turn.

Frame: ENU metres about the convoy, angles CCW from east (radians); times in seconds after T0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from convoy_mav.errors import MissionError
from convoy_mav.planner.l1 import roll_step, settled_radius_m
from convoy_mav.planner.loiter import LoiterModel, eas2tas_isa, store_loiter_turns_m
from convoy_mav.planner.wind import TWO_PI, CircleTrack, groundspeed_mps

# ArduPlane's exit window (verify_loiter_heading): course within 10 deg of the bearing to the
# next waypoint. Leaving that much before E shortens the path by about R_s*(a - sin a) + ...
EXIT_WINDOW_RAD = math.radians(10.0)
# Where on the staging circle the exit E may lie, as the arc flown from the arrival A. ArduPlane
# counts LOITER_TURNS turns only once it is established on the circle (reached_loiter_target),
# which after a tangential arrival takes a few seconds: E must come well after that (ARC_MIN).
# Near a full lap, E must not come just before the count ends (ARC_MAX). PX4's timer expires half
# a staging lap before E, so it needs no margin, but one geometry serves both dialects.
ARC_MIN_RAD = math.radians(100.0)
ARC_MAX_RAD = math.radians(345.0)


@dataclass(frozen=True)
class Options:
    """What the mission builder needs beyond the plan. Defaults are conservative, all overridable."""

    takeoff: bool = True                 # include NAV_TAKEOFF (else the mission starts airborne)
    takeoff_alt_m: float = 30.0          # relative to home
    climb_rate_mps: float = 3.0          # used for the horizontal length of the climb
    takeoff_pitch_deg: float = 15.0      # ArduPlane NAV_TAKEOFF p1 (min pitch)
    min_alt_m: float = 30.0              # every item altitude (relative to home) must lie in
    max_alt_m: float = 500.0             #   [min_alt_m, max_alt_m], takeoff item excepted below
    max_items: int = 500                 # mission capacity of the autopilot (configurable)
    min_separation_m: float = 50.0
    layer_step_m: float | None = None    # transit layer spacing; None = min_separation_m
    max_layers: int = 8
    join_lead_frac: float = 0.5          # t_J = T_entry - join_lead_frac*lap/N
    min_leg_factor: float = 2.5          # leg_m >= min_leg_factor * R_s (PX4 needs > 1.2 R_s)
    launch_clear_m: float | None = None  # separation not judged within this of launch (None: auto)
    wind_e_mps: float = 0.0
    wind_n_mps: float = 0.0
    turn_radius_m: float = 0.0           # the aircraft's minimum turn radius (0: from the plan)
    eas2tas: float = 1.0                 # true / equivalent airspeed at the flight altitude (ISA)
    radius_scale: float = 1.0            # flown / commanded loiter radius of this aircraft
    ardupilot_radius_scale: float = 1.0  # ArduPlane's: eas2tas^2 (build sets radius_scale from it)
    # The heading every aircraft is launched on (compass deg; one runway or catapult direction).
    # None: each aircraft is lined up on its own Flight.takeoff_heading_deg (toward its staging
    # arrival A), the operator's job. Given, the timeline flies what the autopilots do with it:
    # ArduPlane climbs out on the launch heading (it ignores NAV_TAKEOFF's position), so the
    # take-off item is placed on that heading for PX4 too; at the take-off altitude both turn
    # onto the line to A (L1 line capture from the heading error, see _climbout).
    launch_heading_deg: float | None = None
    # With a launch heading: a departure waypoint W this far (metres) beyond the take-off point on
    # the launch heading, at the transit altitude; the turn toward the staging circle is made there
    # (0: turn where the take-off completes). See _climbout.
    departure_m: float = 0.0
    # acceptance radius written into W (ArduPlane NAV_WAYPOINT p2, whole metres; 0: the autopilot's
    # own turn-ahead, WP_RADIUS scaled by the turn angle)
    departure_accept_m: float = 1.0
    takeoff_ground_run_m: float = 41.0   # run to 5 m above the field (ArduPlane SITL logs, below)
    takeoff_ground_run_s: float = 3.4
    takeoff_climb_gradient: float = 0.4  # climb-out height gained per metre flown above 5 m (22 deg)
    launch_turn_roll_deg: float = 45.0   # roll limit in the turn after take-off (ArduPlane
                                         # ROLL_LIMIT_DEG default 45; build: [autopilot]
                                         # roll_limit_deg, PX4 FW_R_LIM 50)
    turn_efficiency: float = 0.75        # V^2/r over g tan(roll) in a turn (ArduPlane SITL logs)
    # Time the staging circle at the radius ArduPlane's L1 settles at (settled_loiter_radius_m)
    # instead of commanded * radius_scale. Off by default: flown by the simulated ArduPlane it
    # moved the relative entry errors by only 0.1-0.3 s (better in still air, worse in wind).
    loiter_settles: bool = False
    # The flown-radius model (planner.loiter) at the flight altitude; given, every loiter is timed
    # at the radius it predicts (staging radius commanded through it when it compensates) and
    # radius_scale / loiter_settles are not used. None: the older scale-only timing.
    loiter: LoiterModel | None = None
    launch_alt_amsl_m: float = 0.0       # home's altitude above sea level (loiter altitudes)
    l1_period_s: float = 15.0            # NAVL1_PERIOD of ArduPilot SITL's plane.parm (firmware 17)
    l1_damping: float = 0.75             # NAVL1_DAMPING default
    roll_tau_s: float = 0.5              # RLL2SRV_TCONST default (build: [autopilot] roll_time_constant_s)
    # roll-rate limit in that turn (deg/s): RLL2SRV_RMAX of ArduPilot SITL's plane.parm, and the
    # fake vehicles' airframe (sim.kinematics); a 62 deg turn takes 0.07 s longer with it
    roll_rate_max_dps: float = 90.0
    # ArduPlane navigates at 10 Hz (Plane.cpp SCHED_TASK(navigate, 10, ...): ModeAuto::navigate ->
    # mission.update -> verify_nav_wp). A leg is found complete on a 10 Hz tick once past its
    # finish line, and the next leg's first L1 demand comes a tick later; between ticks the roll
    # demand is held. In a 65 deg turn that costs 0.11 s more than a continuous law (lab matrix:
    # the aircraft turning most at the departure waypoint arrived 0.09-0.14 s late against the
    # fleet on ArduPlane SITL, as on the fake vehicles, which navigate the same way). 0: continuous.
    nav_dt_s: float = 0.0
    # the least time on the staging hold before its exit, in staging laps (0: any): a crew's
    # aircraft is phased onto its slot's beat there (control.release)
    min_hold_laps: float = 0.0


@dataclass(frozen=True)
class Event:
    """A point of the timeline: what happens, when, where (ENU m, altitude rel. home)."""

    name: str
    t_s: float
    e_m: float
    n_m: float
    alt_m: float


@dataclass(frozen=True)
class Flight:
    """One aircraft's planned flight: geometry, hold, and times (seconds after T0)."""

    index: int
    name: str
    direction: int                  # +1 CCW, -1 CW (paper's sense)
    airspeed_mps: float             # true airspeed flown (the commanded one times opts.eas2tas)
    circle_alt_m: float             # protection circle altitude, relative to home
    transit_alt_m: float            # staging and transit altitude (layer), relative to home
    launch: tuple[float, float]
    takeoff_point: tuple[float, float]
    arrive: tuple[float, float]     # A
    staging_center: tuple[float, float]
    staging_radius_m: float         # as flown (commanded * opts.radius_scale)
    exit: tuple[float, float]       # E
    join: tuple[float, float]       # J
    circle_center: tuple[float, float]
    circle_radius_m: float          # as flown
    leg_m: float
    hold_turns: int                 # k whole staging laps after arrival before the exit pass
    hold_time_s: float              # PX4 LOITER_TIME p1 (timer expires half a lap before E)
    staging_lap_s: float
    t_takeoff_done_s: float
    t_arrive_s: float
    t_exit_s: float                 # also the release time of form (b)
    t_join_s: float
    entry_times_s: tuple[float, ...]  # first entries into the convoy disk after joining
    exit_error_bound_s: float       # ArduPlane's +-10 deg exit window effect on t_join
    climb_short_m: float = 0.0      # climb left for the staging circle (0: layer reached at A)
    staging_cmd_radius_m: float = 0.0   # the radii to command (the flown ones are above)
    circle_cmd_radius_m: float = 0.0
    events: tuple[Event, ...] = field(default=())
    launch_heading_deg: float | None = None   # Options.launch_heading_deg (None: lined up on A)
    launch_turn_deg: float = 0.0    # course change after take-off (or at W) onto the line to A (+ left)
    departure: tuple[float, float] | None = None   # W (Options.departure_m), None without one
    t_departure_s: float = 0.0      # when the aircraft passes W
    # the centres to command (None: the flown ones above): in wind ArduPlane's circle lies a few
    # metres off its commanded centre (LoiterModel.center_offset_m), so the command is moved back
    staging_cmd_center: tuple[float, float] | None = None
    circle_cmd_center: tuple[float, float] | None = None
    # when the take-off starts, seconds after T0 (the crew's launch slot); before it the aircraft
    # stands at `launch`, on the ground
    t_launch_s: float = 0.0

    @property
    def staging_command_center(self) -> tuple[float, float]:
        return self.staging_cmd_center if self.staging_cmd_center is not None else self.staging_center

    @property
    def circle_command_center(self) -> tuple[float, float]:
        return self.circle_cmd_center if self.circle_cmd_center is not None else self.circle_center

    @property
    def transit_points(self) -> tuple[tuple[float, float], ...]:
        """The transit's corners, launch -> (W) -> staging arrival A (ENU metres)."""
        return (self.launch, *((self.departure,) if self.departure is not None else ()), self.arrive)

    @property
    def takeoff_heading_deg(self) -> float:
        """Compass heading of the planned takeoff run. ArduPlane climbs out on the heading it is
        launched on, so line the aircraft up with this; PX4 takes off toward the NAV_TAKEOFF
        position, which lies on it. Without a launch heading it points at A (launch -> takeoff
        point -> A); with one it is that heading."""
        if self.launch_heading_deg is not None:
            return self.launch_heading_deg % 360.0
        th = math.atan2(self.arrive[1] - self.launch[1], self.arrive[0] - self.launch[0])
        return (90.0 - math.degrees(th)) % 360.0

    def position(self, t_s: np.ndarray, wind: tuple[float, float]) -> np.ndarray:
        """Predicted (e, n, alt) at times t_s (array), following this flight's own geometry."""
        return _positions(self, np.asarray(t_s, dtype=float), wind)


def _unit(dx: float, dy: float) -> tuple[float, float]:
    d = math.hypot(dx, dy)
    return dx / d, dy / d


def line_time_s(p: tuple[float, float], q: tuple[float, float], airspeed_mps: float,
                wind: tuple[float, float], climb_mps: float = 0.0) -> float:
    """Seconds to fly the straight ground track p->q (horizontal airspeed reduced by the climb)."""
    d = math.hypot(q[0] - p[0], q[1] - p[1])
    if d == 0.0:
        return 0.0
    v_h = math.sqrt(max(airspeed_mps ** 2 - climb_mps ** 2, 1e-9))
    course = math.atan2(q[1] - p[1], q[0] - p[0])
    gs = float(groundspeed_mps(course, v_h, wind[0], wind[1]))
    if gs <= 0:
        raise MissionError(f"leg {p}->{q}: wind too strong, groundspeed {gs:.1f} m/s")
    return d / gs


def tangent_point(p: tuple[float, float], c: tuple[float, float], radius_m: float,
                  direction: int) -> tuple[float, float] | None:
    """Where the straight line from p touches the circle (c, radius) so that flight continues
    round the circle in `direction` (+1 CCW, -1 CW). None when p is inside the circle."""
    dx, dy = p[0] - c[0], p[1] - c[1]
    d = math.hypot(dx, dy)
    if d <= radius_m * (1 + 1e-9):
        return None
    beta = math.atan2(dy, dx)
    a = math.acos(radius_m / d)
    # Seen from the centre, the tangent point is at beta +- a. At beta + a the line from p arrives
    # moving counter-clockwise round the centre (centre on the left), at beta - a clockwise.
    phi = beta + a if direction > 0 else beta - a
    return c[0] + radius_m * math.cos(phi), c[1] + radius_m * math.sin(phi)


def sweep_rad(c: tuple[float, float], a: tuple[float, float], b: tuple[float, float],
              direction: int) -> float:
    """Angle flown round centre c from point a to point b in `direction`, in [0, 2*pi)."""
    pa = math.atan2(a[1] - c[1], a[0] - c[0])
    pb = math.atan2(b[1] - c[1], b[0] - c[0])
    return ((pb - pa) * direction) % TWO_PI


def _left_normal(tx: float, ty: float) -> tuple[float, float]:
    return -ty, tx


def representable_staging_radius_m(radius_m: float) -> float:
    """Smallest radius >= radius_m that ArduPlane's LOITER_TURNS stores exactly (AP_Mission:
    whole metres up to 255, else tens of metres up to 2550)."""
    if radius_m <= 255:
        return float(math.ceil(radius_m - 1e-9))
    r = float(10 * math.ceil(radius_m / 10 - 1e-9))
    if r > 2550:
        raise MissionError(f"staging loiter radius {radius_m:.0f} m: ArduPlane LOITER_TURNS stores "
                           "at most 2550 m")
    return r


def first_entries(track: CircleTrack, phi_join: float, t_join: float, r_m: float,
                    count: int) -> tuple[float, ...]:
    """Times (after t_join) at which the aircraft, flying `track` from phi_join, crosses into
    the convoy disk (radius r_m about the origin). Sampled at 0.05 deg then refined."""
    n = 7200
    lap = track.lap_s
    out: list[float] = []
    ts = np.linspace(0.0, lap, n + 1)
    phis = track.angles_at(phi_join, ts)
    xs = track.center_e_m + track.radius_m * np.cos(phis)
    ys = track.center_n_m + track.radius_m * np.sin(phis)
    inside = np.hypot(xs, ys) <= r_m
    for j in range(1, n + 1):
        if inside[j] and not inside[j - 1]:
            lo, hi = ts[j - 1], ts[j]
            for _ in range(40):   # bisection on the exact angle
                mid = 0.5 * (lo + hi)
                pe, pn = track.position_after(phi_join, mid)
                if math.hypot(pe, pn) <= r_m:
                    hi = mid
                else:
                    lo = mid
            out.append(hi)
    if not out:
        return ()
    first = sorted(out)
    res = []
    k = 0
    while len(res) < count:
        for t in first:
            res.append(t_join + t + k * lap)
        k += 1
    return tuple(res[:count])


@lru_cache(maxsize=8192)
def line_capture(delta_cdeg: int, course_cdeg: int, airspeed_mps: float, wind_e_mps: float,
                 wind_n_mps: float, period_s: float, damping: float, roll_limit_deg: float,
                 turn_efficiency: float, roll_tau_s: float,
                 roll_rate_max_dps: float = 0.0, nav_dt_s: float = 0.0) -> tuple[float, float]:
    """(seconds, metres along the line) until L1 has captured a straight line that the aircraft
    starts on with its ground course `delta_cdeg` centi-degrees (CCW) off the line's course
    `course_cdeg` (CCW from east), in a steady wind.

    The waypoint law of ArduPlane's AP_L1_Control (update_waypoint; Park, Deyst & How 2004):
    L1 = damping * period * V_g / pi, nu = nu2 + asin(xtrack / L1) (|asin arg| <= 0.7071,
    |nu| <= 90 deg), lateral acceleration 4 damping^2 V_g^2 / L1 * sin(nu), limited by the roll
    limit; the path curves at turn_efficiency * g * tan(roll), roll following its demand with a
    first-order lag roll_tau_s (RLL2SRV_TCONST) at most roll_rate_max_dps (RLL2SRV_RMAX; 0: no
    limit). With nav_dt_s (ArduPlane: 0.1 s) the autopilot navigates on ticks: it flies on
    straight, its old leg's demand, for 1.5 ticks after the line's start (half a tick, on average,
    before it finds the old leg complete, one more before the new leg's first demand) and holds
    each demand for a tick. Integrated at 20 Hz to within 0.5 m and 0.5 deg of the line (at most
    120 s). Cached on whole centi-degrees: every layout is a lookup.
    """
    g = 9.80665
    c = math.radians(course_cdeg / 100.0)
    # line frame: x along the line, y to its left; the wind in that frame
    wx = wind_e_mps * math.cos(c) + wind_n_mps * math.sin(c)
    wy = -wind_e_mps * math.sin(c) + wind_n_mps * math.cos(c)
    delta = math.radians(delta_cdeg / 100.0)
    # air heading whose ground course is delta off the line
    psi = delta - math.asin(max(-1.0, min(1.0, (wy * math.cos(delta) - wx * math.sin(delta)) / airspeed_mps)))
    x = y = 0.0
    roll = 0.0
    a_max = g * math.tan(math.radians(roll_limit_deg))
    dt = 0.05
    t = 0.0
    roll_cmd = 0.0
    next_cmd_s = 1.5 * nav_dt_s          # 0: a demand every step
    while t < 120.0:
        vx = airspeed_mps * math.cos(psi) + wx
        vy = airspeed_mps * math.sin(psi) + wy
        gs = max(math.hypot(vx, vy), 0.1)
        chi = math.atan2(vy, vx)
        if t > 0.5 and abs(y) < 0.5 and abs(chi) < math.radians(0.5):
            return t, x
        if t >= next_cmd_s - 1e-9:
            l1 = damping * period_s * gs / math.pi
            nu = -chi - math.asin(max(-0.7071, min(0.7071, y / l1)))
            nu = max(-0.5 * math.pi, min(0.5 * math.pi, nu))
            a_cmd = 4.0 * damping * damping * gs * gs / l1 * math.sin(nu)      # + left (CCW)
            roll_cmd = math.atan(max(-a_max, min(a_max, a_cmd)) / g)
            next_cmd_s += nav_dt_s
        roll = roll_step(roll, roll_cmd, dt, roll_tau_s, roll_rate_max_dps)
        psi += turn_efficiency * g * math.tan(roll) / airspeed_mps * dt
        x += vx * dt
        y += vy * dt
        t += dt
    return t, x


def settled_loiter_radius_m(aim_radius_m: float, speed_mps: float, opts: Options) -> float:
    """Radius ArduPlane's L1 circle law (AP_L1_Control update_loiter: PD on the radial error with
    Kx = (2 pi / NAVL1_PERIOD)^2 plus the centripetal term V^2 / r) settles at when the airframe
    turns with only k = opts.turn_efficiency of the demanded acceleration: k (Kx e + V^2/r) = V^2/r
    with e = r - R gives Kx r^2 - Kx R r - V^2 (1/k - 1) = 0. With k = 0.75 and NAVL1_PERIOD 15 s
    this reproduces the real ArduPlane SITL logs in shared/data/arduplane (aim 151.5 / 201.9 m at
    23.5 m/s -> 158.2 / 207.0 m; flown 158.1 / 206.9 m)."""
    return settled_radius_m(aim_radius_m, speed_mps, period_s=opts.l1_period_s, turn_efficiency=opts.turn_efficiency)


CAPTURE_STEP_DEG = 0.5      # heading-error grid of capture_interp
CAPTURE_COURSE_STEP_DEG = 5.0   # line-course grid in wind (calm air: the course does not matter)


def capture_interp(delta_rad: float, course_rad: float, V: float, wind: tuple[float, float],
                   opts: Options) -> tuple[float, float]:
    """line_capture on a 0.5 deg grid of heading errors and, in wind, a 5 deg grid of line
    courses, bilinearly interpolated (continuous in the layout search). The course is
    interpolated, not rounded: in 6 m/s wind the capture's time loss changes by up to 0.07 s per
    degree of course, and rounding it left the lab's ArduPlane SITL entries up to 0.2 s off."""
    calm = wind[0] == 0.0 and wind[1] == 0.0
    x = math.degrees(delta_rad) / CAPTURE_STEP_DEG
    i0 = math.floor(x)
    w = x - i0
    args = (round(V, 3), round(wind[0], 3), round(wind[1], 3), opts.l1_period_s, opts.l1_damping,
            opts.launch_turn_roll_deg, opts.turn_efficiency, opts.roll_tau_s, opts.roll_rate_max_dps,
            opts.nav_dt_s)
    if calm:
        courses = ((0, 1.0),)
    else:
        y = math.degrees(course_rad) / CAPTURE_COURSE_STEP_DEG
        j0 = math.floor(y)
        v = y - j0
        courses = ((int(round(j0 * CAPTURE_COURSE_STEP_DEG * 100)), 1.0 - v),
                   (int(round((j0 + 1) * CAPTURE_COURSE_STEP_DEG * 100)), v))
    t = d = 0.0
    for c, wc in courses:
        t0, x0 = line_capture(int(round(i0 * CAPTURE_STEP_DEG * 100)), c, *args)
        t1, x1 = line_capture(int(round((i0 + 1) * CAPTURE_STEP_DEG * 100)), c, *args)
        t += wc * (t0 + w * (t1 - t0))
        d += wc * (x0 + w * (x1 - x0))
    return t, d


def _climbout(launch: tuple[float, float], heading_deg: float, opts: Options, V: float,
              wind: tuple[float, float], C: tuple[float, float], R_s: float, direction: int,
              transit_alt_m: float = 0.0):
    """Take-off on a given launch heading, then the leg to the staging circle (centre C).

    Both autopilots climb out straight on the launch heading to the take-off altitude (ArduPlane
    holds it; PX4 tracks the line to the NAV_TAKEOFF position, which is placed on it). The
    horizontal run is the ground run plus the climb at the climb-out gradient, as ArduPlane SITL
    flies it (shared/data/arduplane logs: 5 m above the field after 41 m / 3.3-3.4 s, 30 m after
    102-104 m / 6.1-6.3 s, 60 m after 175 m / 9.2-9.3 s: 22 deg above 5 m). At the take-off
    altitude the autopilot tracks the line from where it is to A (ArduPlane: no cross-track
    from the take-off, AP_Mission next_wp_crosstrack false), which is the tangent from there to
    the staging circle; it starts on that line with its launch heading, so the leg costs the L1
    capture of a line from a heading error (line_capture) and then the rest of the line.
    Returns dict(TK, t_to, A, t_arr) or None when the line is too short to capture.

    With opts.departure_m > 0 the turn is not made where the take-off completes but at a
    departure waypoint W that far further on the launch heading, at the transit altitude, with a
    1 m acceptance radius (ArduPlane switches legs only once past W's finish line, whatever
    WP_RADIUS and the turn angle). Every aircraft then flies the same path to W: the take-off
    drift in wind, the climb (ArduPlane slopes it over the leg TK->W) and the weaker wind near
    the ground (ArduPilot SITL's SIM_WIND_T square-root profile below 60 m) are common to the
    fleet. What differs per aircraft is only the turn at W, flown from on the line with the
    line's ground course: the L1 capture that line_capture integrates.
    """
    th = math.radians(90.0 - heading_deg)
    u = (math.cos(th), math.sin(th))
    climb_m = max(0.0, opts.takeoff_alt_m - 5.0) / opts.takeoff_climb_gradient
    d_run = opts.takeoff_ground_run_m + climb_m
    TK = (launch[0] + d_run * u[0], launch[1] + d_run * u[1])
    run_end = (launch[0] + opts.takeoff_ground_run_m * u[0], launch[1] + opts.takeoff_ground_run_m * u[1])
    t_to = opts.takeoff_ground_run_s + line_time_s(run_end, TK, V, wind)
    W = None
    t_w = t_to
    start = TK
    if opts.departure_m > 0.0:
        W = (TK[0] + opts.departure_m * u[0], TK[1] + opts.departure_m * u[1])
        # L1 tracks the line TK->W: the ground course is the line's; the climb to the transit
        # altitude is spread over it (ArduPlane's altitude slope), slowing the horizontal speed
        vz = max(0.0, transit_alt_m - opts.takeoff_alt_m) * V / opts.departure_m
        t_w = t_to + line_time_s(TK, W, V, wind, min(vz, 0.9 * V))
        start = W
        chi0 = th
    A = tangent_point(start, C, R_s, direction)
    if A is None:
        return None
    course = math.atan2(A[1] - start[1], A[0] - start[0])
    if W is None:
        gs_dir = groundspeed_mps(th, V, wind[0], wind[1])        # ground course on the launch heading
        # ground course at take-off: the heading with the wind (the run is along the heading)
        chi0 = math.atan2(V * math.sin(th) + wind[1], V * math.cos(th) + wind[0]) if gs_dir > 0 else th
    delta = (chi0 - course + math.pi) % TWO_PI - math.pi
    t_cap, x_cap = capture_interp(delta, course, V, wind, opts)
    d_line = math.hypot(A[0] - start[0], A[1] - start[1])
    if d_line < x_cap + 1.0:
        return None
    t_arr = t_w + t_cap + line_time_s((start[0] + x_cap * math.cos(course), start[1] + x_cap * math.sin(course)),
                                      A, V, wind)
    return dict(TK=TK, t_to=t_to, A=A, t_arr=t_arr, d_line=d_line, turn_rad=delta, W=W, t_w=t_w)


def command_center(center: tuple[float, float], model: LoiterModel, commanded_m: float, direction: int,
                   wind: tuple[float, float]) -> tuple[float, float]:
    """The centre to command for a loiter that is to be flown about `center` (ENU metres):
    moved back by where the autopilot's circle lies off its commanded centre in this wind
    (LoiterModel.center_offset_m; direction +1 CCW). Unchanged in still air, for PX4, or with
    compensation off."""
    w = math.hypot(*wind)
    if not model.compensate or w <= 0.0:
        return center
    along, across = model.center_offset_m(commanded_m, clockwise=direction < 0)
    ux, uy = wind[0] / w, wind[1] / w
    return (center[0] - along * ux + across * uy, center[1] - along * uy - across * ux)


def loiter_at(opts: Options, autopilot: str, alt_rel_m: float) -> LoiterModel:
    """opts.loiter at a loiter altitude (metres above home): the autopilot's EAS2TAS there."""
    m = opts.loiter
    if m.autopilot != autopilot:
        m = replace(m, autopilot=autopilot)
    return m.at(eas2tas=eas2tas_isa(opts.launch_alt_amsl_m + alt_rel_m), tas_mps=m.tas_mps)


def plan_flight(*, index: int, name: str, launch: tuple[float, float], circle_center: tuple[float, float],
                circle_radius_m: float, direction: int, airspeed_mps: float, phase_rad: float,
                circle_alt_m: float, transit_alt_m: float, t_join_s: float, r_m: float,
                opts: Options, n_entries: int = 3, entries_after_s: float | None = None,
                t_launch_s: float = 0.0) -> Flight:
    """Lay out and time one aircraft's flight so that it is on its slot when it reaches J at t_join_s.

    `t_launch_s`: when this aircraft starts its take-off, seconds after T0 (a crew launches one at
    a time, [launch] interval_s); it stands at `launch` until then and its hold absorbs the wait.

    `phase_rad` is the slot's angle about its circle centre at plan time 0; `t_join_s` is this
    aircraft's join time (seconds after T0, the common start): any time puts it on its slot,
    the builder picks one whose staging geometry is robust. Entries into the convoy disk are
    listed from `entries_after_s` (default: the join). Raises MissionError when no staging
    geometry reaches J at t_join_s with a safe exit arc.
    """
    wind = (opts.wind_e_mps, opts.wind_n_mps)
    # Fly what the autopilot flies: the commanded (equivalent) airspeed is flown as true airspeed,
    # and ArduPlane widens every loiter by EAS2TAS^2 (loiter_radius()); opts carries both.
    V = airspeed_mps * opts.eas2tas
    circle_cmd = circle_radius_m
    circle_radius_m = circle_cmd * opts.radius_scale
    if opts.loiter is not None:
        circle_radius_m = loiter_at(opts, opts.loiter.autopilot, circle_alt_m).flown_m(circle_cmd)
    track = circle_track(tuple(circle_center), circle_radius_m, direction, V, wind)
    phi_j = track.angle_after(phase_rad, t_join_s)        # the slot's angle at t_J
    J = track.point(phi_j)
    tx, ty = -math.sin(phi_j) * direction, math.cos(phi_j) * direction   # flight direction at J
    nx, ny = _left_normal(tx, ty)
    if direction < 0:
        nx, ny = -nx, -ny                                  # centre side of a CW turn is the right
    if opts.loiter is not None:
        ms = loiter_at(opts, opts.loiter.autopilot, transit_alt_m)
        if ms.compensate:
            # the staging circle flown as wide as the protection circle (at least the turn radius)
            R_s_cmd = ms.command_for(max(circle_radius_m, opts.turn_radius_m), store_loiter_turns_m)
        else:
            R_s_cmd = representable_staging_radius_m(max(circle_cmd, opts.turn_radius_m))
        R_s = ms.flown_m(R_s_cmd)
    else:
        R_s_cmd = representable_staging_radius_m(max(circle_cmd, opts.turn_radius_m))
        R_s = R_s_cmd * opts.radius_scale
        if opts.loiter_settles:
            R_s = settled_loiter_radius_m(R_s, V, opts)
    staging_track0 = CircleTrack(0.0, 0.0, R_s, direction, V, *wind)
    lap_s = staging_track0.lap_s
    to_t = opts.takeoff_alt_m / opts.climb_rate_mps if opts.takeoff else 0.0

    def layout(leg: float):
        E = (J[0] - leg * tx, J[1] - leg * ty)
        C = (E[0] + R_s * nx, E[1] + R_s * ny)
        if opts.launch_heading_deg is not None and opts.takeoff:
            return layout_heading(E, C)
        A = tangent_point(launch, C, R_s, direction)
        if A is None:
            return None
        u = _unit(A[0] - launch[0], A[1] - launch[1])
        d_la = math.hypot(A[0] - launch[0], A[1] - launch[1])
        vz = min(opts.climb_rate_mps, 0.9 * V)
        v_h = math.sqrt(V * V - vz * vz)
        # takeoff climbs along L->A for to_t seconds and must end before A; the climb to the layer
        # follows on TK->A (ArduPlane spreads it over the leg, PX4 climbs at its rate). What does
        # not fit is finished on the staging circle (reported as climb_short_m).
        d_to = v_h * to_t
        if d_la < d_to + 1.0:
            return None
        TK = (launch[0] + d_to * u[0], launch[1] + d_to * u[1])
        t_to = line_time_s(launch, TK, V, wind, vz) if opts.takeoff else 0.0
        t_tkA = line_time_s(TK, A, V, wind)
        t_arr = t_to + t_tkA
        alpha = sweep_rad(C, A, E, direction)
        ctr = CircleTrack(C[0], C[1], R_s, direction, V, *wind)
        phi_a = math.atan2(A[1] - C[1], A[0] - C[0])
        t_arc = ctr.time_s(phi_a, alpha)
        t_leg = line_time_s(E, J, V, wind)
        short = max(0.0, (transit_alt_m - (opts.takeoff_alt_m if opts.takeoff else transit_alt_m))
                    - vz * (d_la - d_to) / v_h)
        return dict(E=E, C=C, A=A, TK=TK, t_to=t_to, t_arr=t_arr, alpha=alpha, t_arc=t_arc, short=short,
                    t_leg=t_leg, d_tkA=math.hypot(A[0] - TK[0], A[1] - TK[1]))

    def layout_heading(E, C):
        co = _climbout(launch, opts.launch_heading_deg, opts, V, wind, C, R_s, direction, transit_alt_m)
        if co is None:
            return None
        A, TK = co["A"], co["TK"]
        alpha = sweep_rad(C, A, E, direction)
        ctr = CircleTrack(C[0], C[1], R_s, direction, V, *wind)
        phi_a = math.atan2(A[1] - C[1], A[0] - C[0])
        t_arc = ctr.time_s(phi_a, alpha)
        t_leg = line_time_s(E, J, V, wind)
        vz = min(opts.climb_rate_mps, 0.9 * V)
        # the climb to the layer follows the take-off altitude, on the line to A
        climb_on_m = co["d_line"] + (opts.departure_m if co["W"] is not None else 0.0)
        short = max(0.0, (transit_alt_m - opts.takeoff_alt_m) - vz * climb_on_m / V)
        return dict(E=E, C=C, A=A, TK=TK, t_to=co["t_to"], t_arr=co["t_arr"], alpha=alpha,
                    t_arc=t_arc, short=short, t_leg=t_leg, d_tkA=co["d_line"], turn_rad=co["turn_rad"],
                    W=co["W"], t_w=co["t_w"])

    leg_min = max(opts.min_leg_factor * R_s, 1.3 * R_s)
    leg_span = V * lap_s * 2.5 + 4 * R_s
    grid = np.linspace(leg_min, leg_min + leg_span, 200)
    vals = [layout(float(leg)) for leg in grid]
    ok = np.array([g is not None and ARC_MIN_RAD <= g["alpha"] <= ARC_MAX_RAD for g in vals])
    fits = np.array([g is not None and g["short"] == 0.0 for g in vals])
    if (ok & fits).any():
        ok = ok & fits
    base = np.array([g["t_arr"] + g["t_arc"] + g["t_leg"] if g is not None else np.inf for g in vals])
    pair_ok = ok[1:] & ok[:-1]

    t_own_join = t_join_s - t_launch_s      # the join time on this aircraft's own clock (take-off = 0)

    def total(leg: float, k: int) -> float | None:
        gm = layout(leg)
        if gm is None:
            return None
        return gm["t_arr"] + gm["t_arc"] + k * lap_s + gm["t_leg"] - t_own_join

    best = None
    # With a launch heading the turn after take-off is flown by L1, not planned: prefer the
    # solution needing the smallest one (its time depends on the climb-out length as
    # d * (1 - cos turn), which is the least certain part of the take-off). Otherwise the first.
    pick_turn = opts.launch_heading_deg is not None and opts.takeoff
    cands: list[tuple[float, int, float]] = []
    if ok.any():
        k_max = int(max(0.0, (t_own_join - base[ok].min()) // lap_s)) + 1
        for k in range(0, min(k_max, 255) + 1):
            f = base + k * lap_s - t_own_join
            cross = pair_ok & (np.sign(f[1:]) != np.sign(f[:-1]))
            idx = np.flatnonzero(cross)
            for j in (idx + 1 if pick_turn else idx[:1] + 1):
                j = int(j)
                lo, hi, flo, fhi = float(grid[j - 1]), float(grid[j]), float(f[j - 1]), float(f[j])
                # the total time is smooth between grid points: a bracketed secant (Illinois) finds
                # the leg to 1 us in a few layouts where bisection took 50 (crew plans try many k)
                fm, mid = None, 0.5 * (lo + hi)
                for _ in range(40):
                    mid = hi - fhi * (hi - lo) / (fhi - flo) if fhi != flo else 0.5 * (lo + hi)
                    if not lo < mid < hi:
                        mid = 0.5 * (lo + hi)
                    fm = total(mid, k)
                    if fm is None:       # no layout between two that have one: not this crossing
                        break
                    if abs(fm) < 1e-6 or hi - lo < 1e-9:
                        break
                    if (fm < 0) == (fhi < 0):
                        hi, fhi = mid, fm
                        flo *= 0.5
                    else:
                        lo, flo = mid, fm
                        fhi *= 0.5
                leg_k = mid
                g_k = layout(leg_k) if fm is not None else None
                if g_k is None:
                    continue
                if g_k["t_arc"] + k * lap_s < opts.min_hold_laps * lap_s:
                    continue             # too short a hold to phase the aircraft on it
                cands.append((abs(g_k.get("turn_rad", 0.0)) if pick_turn else 0.0, k, leg_k))
            if cands and not pick_turn:
                break
    if cands:
        _turn, k_b, leg_b = min(cands, key=lambda c: (round(c[0], 3), c[1]))
        best = (k_b, leg_b)
    if best is None:
        earliest = t_launch_s + (float(base[np.isfinite(base)].min()) if np.isfinite(base).any() else math.inf)
        raise MissionError(f"{name}: cannot reach its join point by t={t_join_s:.1f} s with a safe "
                           f"staging exit (earliest arrival {earliest:.1f} s); plan a later join")
    k, leg = best
    g = layout(leg)
    staging_cmd_c = circle_cmd_c = None
    if opts.loiter is not None:
        staging_cmd_c = command_center(g["C"], ms, R_s_cmd, direction, wind)
        circle_cmd_c = command_center(tuple(circle_center), loiter_at(opts, opts.loiter.autopilot, circle_alt_m),
                                      circle_cmd, direction, wind)
    t0 = t_launch_s
    t_exit = t0 + g["t_arr"] + g["t_arc"] + k * lap_s
    t_join = t_exit + g["t_leg"]
    hold_time = max(0.0, round(t_exit - t0 - g["t_arr"] - 0.5 * lap_s, 1))
    t_from = t_join if entries_after_s is None else max(t_join, entries_after_s)
    entries = first_entries(track, track.angle_after(phi_j, t_from - t_join), t_from, r_m, n_entries)
    if not entries and math.hypot(*circle_center) + circle_radius_m <= r_m:
        entries = (t_from,)          # r >= R: the whole circle is inside the disk, covering from here
    # ArduPlane may leave up to 10 deg (course) before E; the path change is second order:
    # arc a*R_s replaced by a chord, plus the leg's cos error -> bound on the time saved.
    a = EXIT_WINDOW_RAD
    exit_err = (R_s * (a - math.sin(a)) + R_s * (1 - math.cos(a)) * math.tan(a / 2)) / max(V - math.hypot(*wind), 1.0)
    ev = [Event("start", t0, launch[0], launch[1], 0.0)]
    if opts.takeoff:
        ev.append(Event("takeoff_done", t0 + g["t_to"], g["TK"][0], g["TK"][1], opts.takeoff_alt_m))
    if g.get("W") is not None:
        ev.append(Event("departure", t0 + g["t_w"], g["W"][0], g["W"][1], transit_alt_m))
    ev += [Event("staging_arrive", t0 + g["t_arr"], g["A"][0], g["A"][1], transit_alt_m),
           Event("staging_exit", t_exit, g["E"][0], g["E"][1], transit_alt_m),
           Event("join", t_join, J[0], J[1], circle_alt_m)]
    for m, t in enumerate(entries):
        pe, pn = track.position_after(phase_rad, t)
        ev.append(Event(f"entry{m}", t, pe, pn, circle_alt_m))
    return Flight(index=index, name=name, direction=direction, airspeed_mps=V,
                  circle_alt_m=circle_alt_m, transit_alt_m=transit_alt_m, launch=launch,
                  takeoff_point=g["TK"], arrive=g["A"], staging_center=g["C"], staging_radius_m=R_s,
                  exit=g["E"], join=J, circle_center=circle_center, circle_radius_m=circle_radius_m,
                  leg_m=leg, hold_turns=k, hold_time_s=hold_time, staging_lap_s=lap_s,
                  t_takeoff_done_s=t0 + g["t_to"], t_arrive_s=t0 + g["t_arr"], t_exit_s=t_exit,
                  t_join_s=t_join, entry_times_s=entries, exit_error_bound_s=exit_err,
                  climb_short_m=g["short"], staging_cmd_radius_m=R_s_cmd, circle_cmd_radius_m=circle_cmd,
                  events=tuple(ev), launch_heading_deg=opts.launch_heading_deg if opts.takeoff else None,
                  launch_turn_deg=-math.degrees(g.get("turn_rad", 0.0)),
                  departure=g.get("W"), t_departure_s=t0 + g["t_w"] if g.get("W") is not None else 0.0,
                  staging_cmd_center=staging_cmd_c, circle_cmd_center=circle_cmd_c, t_launch_s=t0)


_POS_CACHE: dict = {}


def _cached_positions(f: Flight, t: np.ndarray, wind: tuple[float, float]) -> np.ndarray:
    key = (id(f), t.size, float(t[0]), float(t[-1]), wind)
    hit = _POS_CACHE.get(key)
    if hit is not None and hit[0] is f:
        return hit[1]
    if len(_POS_CACHE) > 256:
        _POS_CACHE.clear()
    pos = _positions(f, t, wind)
    _POS_CACHE[key] = (f, pos)
    return pos


@lru_cache(maxsize=512)
def circle_track(center: tuple[float, float], radius_m: float, direction: int, airspeed_mps: float,
                 wind: tuple[float, float]) -> CircleTrack:
    """A CircleTrack, cached: its time table is costly to build and reused across calls."""
    return CircleTrack(float(center[0]), float(center[1]), float(radius_m), int(direction),
                       float(airspeed_mps), float(wind[0]), float(wind[1]))


def _positions(f: Flight, t: np.ndarray, wind: tuple[float, float]) -> np.ndarray:
    """(e, n, alt) along the flight at times t: the piecewise geometry of plan_flight."""
    out = np.zeros((t.size, 3))
    V = f.airspeed_mps
    L, TK, A, E, J = f.launch, f.takeoff_point, f.arrive, f.exit, f.join
    t_tk = f.t_takeoff_done_s
    stg = circle_track(f.staging_center, f.staging_radius_m, f.direction, V, wind)
    prt = circle_track(f.circle_center, f.circle_radius_m, f.direction, V, wind)
    phi_a = math.atan2(A[1] - f.staging_center[1], A[0] - f.staging_center[0])
    phi_j = math.atan2(J[1] - f.circle_center[1], J[0] - f.circle_center[0])
    alt0 = 0.0
    alt_tk = f.events[1].alt_m if t_tk > f.t_launch_s else f.transit_alt_m
    t_l = f.t_launch_s
    for idx, ti in enumerate(t):
        if t_l > 0 and ti <= t_l:
            out[idx] = (L[0], L[1], alt0)      # standing at its launch point
        elif ti <= t_tk and t_tk > t_l:
            s = (ti - t_l) / (t_tk - t_l)
            out[idx] = (L[0] + s * (TK[0] - L[0]), L[1] + s * (TK[1] - L[1]), alt0 + s * (alt_tk - alt0))
        elif f.departure is not None and ti <= f.t_departure_s:
            W = f.departure
            s = (ti - t_tk) / max(f.t_departure_s - t_tk, 1e-9)
            out[idx] = (TK[0] + s * (W[0] - TK[0]), TK[1] + s * (W[1] - TK[1]),
                        alt_tk + s * (f.transit_alt_m - alt_tk))
        elif f.departure is not None and ti <= f.t_arrive_s:
            W = f.departure
            s = (ti - f.t_departure_s) / max(f.t_arrive_s - f.t_departure_s, 1e-9)
            out[idx] = (W[0] + s * (A[0] - W[0]), W[1] + s * (A[1] - W[1]), f.transit_alt_m)
        elif ti <= f.t_arrive_s:
            span = max(f.t_arrive_s - t_tk, 1e-9)
            s = (ti - t_tk) / span
            out[idx] = (TK[0] + s * (A[0] - TK[0]), TK[1] + s * (A[1] - TK[1]),
                        alt_tk + s * (f.transit_alt_m - alt_tk))
        elif ti <= f.t_exit_s:
            pe, pn = stg.point(float(stg.angles_at(phi_a, np.array([ti - f.t_arrive_s]))[0]))
            out[idx] = (pe, pn, f.transit_alt_m)
        elif ti <= f.t_join_s:
            s = (ti - f.t_exit_s) / max(f.t_join_s - f.t_exit_s, 1e-9)
            out[idx] = (E[0] + s * (J[0] - E[0]), E[1] + s * (J[1] - E[1]),
                        f.transit_alt_m + s * (f.circle_alt_m - f.transit_alt_m))
        else:
            pe, pn = prt.point(float(prt.angles_at(phi_j, np.array([ti - f.t_join_s]))[0]))
            out[idx] = (pe, pn, f.circle_alt_m)
    return out


@dataclass(frozen=True)
class Separation:
    """The closest predicted approach between two aircraft (3-D, metres)."""

    min_m: float
    pair: tuple[str, str]
    t_s: float
    horizontal_m: float
    vertical_m: float


def min_separation(flights: list[Flight], wind: tuple[float, float], *, t_end_s: float,
                   launch_clear_m: float, step_s: float = 1.0, pairs_with: int = 0,
                   before_join_only: bool = False) -> Separation | None:
    """Closest approach of every pair over [0, t_end_s], ignoring samples where either aircraft is
    still within launch_clear_m of its launch point (aircraft leave the launch area one by one).
    pairs_with: only pairs whose second member has index >= it. before_join_only: ignore the
    times when both aircraft of a pair are already on their circles (the planner's layers)."""
    if len(flights) < 2:
        return None
    t = np.arange(0.0, t_end_s + step_s, step_s)
    tracks = [_cached_positions(f, t, wind) for f in flights]
    valid = [np.hypot(tr[:, 0] - f.launch[0], tr[:, 1] - f.launch[1]) > launch_clear_m
             for f, tr in zip(flights, tracks)]
    best: Separation | None = None
    for i in range(len(flights)):
        for j in range(max(i + 1, pairs_with), len(flights)):
            ok = valid[i] & valid[j]
            if before_join_only:
                ok = ok & ~((t > flights[i].t_join_s) & (t > flights[j].t_join_s))
            if not ok.any():
                continue
            d = tracks[i][:, :3] - tracks[j][:, :3]
            dist = np.where(ok, np.sqrt((d ** 2).sum(axis=1)), np.inf)
            m = int(np.argmin(dist))
            if best is None or dist[m] < best.min_m:
                best = Separation(float(dist[m]), (flights[i].name, flights[j].name), float(t[m]),
                                  float(math.hypot(d[m, 0], d[m, 1])), float(abs(d[m, 2])))
    return best


# --- sensitivity: what a speed or radius error does to the entry spacing ----------------------

def retimed_first_entry_s(f: Flight, *, speed_factor: float, radius_delta_m: float,
                          wind: tuple[float, float], r_m: float, opts: Options,
                          from_exit: bool = False) -> tuple[float, float]:
    """(first entry into the convoy disk, lap of the protection circle), seconds after T0, for the
    flight's own geometry flown at speed_factor times its true airspeed on loiters radius_delta_m
    wider than timed (the same error on every aircraft: a pitot calibration, a model bias). The
    take-off ground run takes its fixed time; everything after it is distance flown in the wind."""
    V = f.airspeed_mps * speed_factor
    if from_exit:
        # released from its hold at E on time by the ground (form b): only what follows counts
        return _retimed_after_exit(f, f.t_exit_s, V, radius_delta_m, wind, r_m)
    run_s = opts.takeoff_ground_run_s if opts.takeoff else 0.0
    t = f.t_launch_s + run_s + line_time_s(f.launch, f.takeoff_point, V, wind) * (
        1.0 - (opts.takeoff_ground_run_m / max(math.dist(f.launch, f.takeoff_point), 1e-9) if opts.takeoff else 0.0))
    if f.departure is not None:
        t += line_time_s(f.takeoff_point, f.departure, V, wind) + line_time_s(f.departure, f.arrive, V, wind)
    else:
        t += line_time_s(f.takeoff_point, f.arrive, V, wind)
    C, Rs = f.staging_center, f.staging_radius_m + radius_delta_m
    st = circle_track(C, Rs, f.direction, V, wind)
    pa = math.atan2(f.arrive[1] - C[1], f.arrive[0] - C[0])
    pe = math.atan2(f.exit[1] - C[1], f.exit[0] - C[0])
    sweep = ((pe - pa) * f.direction) % TWO_PI + TWO_PI * f.hold_turns
    t += st.time_s(pa, sweep)
    return _retimed_after_exit(f, t, V, radius_delta_m, wind, r_m)


def _retimed_after_exit(f: Flight, t: float, V: float, radius_delta_m: float, wind: tuple[float, float],
                        r_m: float) -> tuple[float, float]:
    """retimed_first_entry_s from the staging exit E, passed at t (s after T0)."""
    t += line_time_s(f.exit, f.join, V, wind)
    O = f.circle_center
    R = f.circle_radius_m + radius_delta_m
    mt = circle_track(O, R, f.direction, V, wind)
    pj = math.atan2(f.join[1] - O[1], f.join[0] - O[0])
    # the entry into the convoy disk: the circle's points within r_m of the origin are the arc
    # beta +- h about the point nearest the origin (beta = angle of -O); entered at its start
    d = math.hypot(*O)
    if d <= 0.0:
        return t, mt.lap_s
    c = (d * d + R * R - r_m * r_m) / (2.0 * R * d)
    if not -1.0 < c < 1.0:
        return t, mt.lap_s
    beta = math.atan2(-O[1], -O[0])
    phi_in = beta - f.direction * math.acos(c)
    return t + mt.time_s(pj, ((phi_in - pj) * f.direction) % TWO_PI), mt.lap_s


def entry_error_bound_s(flights, *, speed_frac: float, radius_m: float, wind: tuple[float, float],
                        r_m: float, opts: Options, from_exit: bool = False) -> float:
    """Worst change of any aircraft's entry relative to the fleet's spacing (scaled with the lap
    actually flown) when every aircraft flies speed_frac faster or slower and its loiters up to
    radius_m wider or narrower than the timeline assumes. 0 for a single aircraft."""
    flights = list(flights)
    if len(flights) < 2:
        return 0.0
    nominal = [retimed_first_entry_s(f, speed_factor=1.0, radius_delta_m=0.0, wind=wind, r_m=r_m, opts=opts,
                                     from_exit=from_exit) for f in flights]
    pattern = [e - nominal[0][0] for e, _ in nominal]
    lap0 = nominal[0][1]
    worst = 0.0
    for sf in (1.0 - speed_frac, 1.0, 1.0 + speed_frac):
        for dr in (-radius_m, 0.0, radius_m):
            if sf == 1.0 and dr == 0.0:
                continue
            got = [retimed_first_entry_s(f, speed_factor=sf, radius_delta_m=dr, wind=wind, r_m=r_m, opts=opts,
                                         from_exit=from_exit) for f in flights]
            lap = got[0][1]
            errs = []
            for (e, _), p in zip(got, pattern):
                d = (e - got[0][0]) - p * lap / lap0
                errs.append((d + 0.5 * lap) % lap - 0.5 * lap)
            mean = sum(errs) / len(errs)
            worst = max(worst, max(abs(x - mean) for x in errs))
    return worst
