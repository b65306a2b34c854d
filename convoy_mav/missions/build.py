"""Plan -> every aircraft's timed flight and its mission in its autopilot's dialect (pure).

`build_fleet(plan)` lays out and times all flights (`timeline.plan_flight`), picks the common join
time, gives aircraft whose transit tracks would come closer than the plan's min_separation_m
distinct transit altitude layers, and reports the closest predicted approach.
`build_missions(plan)` turns that into MissionItem lists (ardupilot.py / px4.py) and checks
each against what its autopilot can fly (`validate`).

Two timing forms share one geometry and one timeline:
- "mission" (a): every aircraft starts its mission at T0; the staging hold (ArduPlane
  LOITER_TURNS k, PX4 LOITER_TIME) ends by itself at the exit point E at t_exit.
- "release" (b): the staging hold is LOITER_UNLIM (waits for ever, never a clock that can wait a
  day); the ground sets the current item to the join waypoint at T0 + release_s (= t_exit, when
  the aircraft is nominally at E). The schedule lists release_s per aircraft.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

from convoy_mav.errors import MissionError
from convoy_mav.geo import earth_of, geodetic2enu
from convoy_mav.missions import timeline as tl
from convoy_mav.missions.items import MissionItem
from convoy_mav.planner.loiter import LoiterModel, eas2tas_isa, loiter_model
from convoy_mav.planner.wind import wind_vector_mps
from convoy_mav.scenario import AutopilotSpec

TIMINGS = ("mission", "release")


@dataclass(frozen=True)
class Fleet:
    """All flights of a plan, with the common times and the separation found."""

    flights: tuple[tl.Flight, ...]
    t_join_s: float            # common join time, seconds after T0
    t_entry_s: float           # first entry of aircraft 0 (T_entry); aircraft i at + i*lap/N
    lap_s: float               # lap as flown (true airspeed, flown radius): entries lap_s/N apart
    separation: tl.Separation | None
    transit_layers: tuple[int, ...]
    options: tl.Options
    warnings: tuple[str, ...]
    # the worst entry error (s, relative to the fleet) the missions leave when every aircraft
    # flies entry_error_speed_frac faster/slower and its loiters entry_error_radius_m wider/narrower
    entry_error_s: float = 0.0
    entry_error_speed_frac: float = 0.0
    entry_error_radius_m: float = 0.0


def _get(obj, path: str, default=None):
    for part in path.split("."):
        if obj is None or not hasattr(obj, part):
            return default
        obj = getattr(obj, part)
    return default if obj is None else obj


def min_turn_radius_m(plan) -> float:
    """The tightest ground circle the aircraft can hold in the plan's wind (from the scenario)."""
    if getattr(plan, "min_turn_radius_m", 0.0):
        return float(plan.min_turn_radius_m)
    sc = plan.scenario
    bank = _get(sc, "aircraft.max_bank_deg")
    v = float(_get(sc, "aircraft.airspeed_mps", plan.aircraft[0].airspeed_mps))
    w = float(_get(sc, "wind.speed_mps", 0.0))
    if bank:
        return (v + w) ** 2 / (9.80665 * math.tan(math.radians(float(bank))))
    given = _get(sc, "aircraft.turn_radius_m")
    return float(given) if given else float(plan.turn_radius_m)


def eas2tas_at(alt_amsl_m: float, air_temp_c: float) -> float:
    """True / equivalent airspeed in air of ISA pressure at alt_amsl_m but temperature air_temp_c:
    sqrt(rho0 / rho), rho = p / (R T), p = 101325 (1 - 2.25577e-5 h)^5.25588 Pa."""
    p = 101325.0 * (1.0 - 2.25577e-5 * alt_amsl_m) ** 5.25588
    return math.sqrt(1.225 / (p / (287.053 * (air_temp_c + 273.15))))


def _launch_heading_deg(plan) -> float | None:
    """The heading every aircraft is launched on, when the plan or scenario states one
    (plan.launch_heading_deg or [launch] heading_deg); None: each is lined up on its own."""
    h = getattr(plan, "launch_heading_deg", None)
    if h is None:
        h = _get(plan.scenario, "launch.heading_deg")
    return None if h is None else float(h) % 360.0


def launch_interval_s(plan) -> float:
    """The crew's launch cadence, seconds (plan.launch_interval_s or [launch] interval_s; 0: all
    at T0)."""
    v = getattr(plan, "launch_interval_s", None)
    if v is None:
        v = _get(plan.scenario, "launch.interval_s", 0.0)
    return float(v or 0.0)


def crew_layer_step_m(plan, opts) -> float:
    """Height between two crew-launched aircraft's hold layers (metres): the scenario's
    min_vertical_separation_m plus twice its altitude_tolerance_m (missions.landing.vertical_step_m),
    at least the layer spacing."""
    from convoy_mav.missions.landing import vertical_step_m

    return max(vertical_step_m(plan), float(opts.layer_step_m or 0.0))


def default_timing(plan) -> str:
    """"release" when the crew launches one at a time ([launch] interval_s > 0): each aircraft
    waits on its hold and the ground releases it by position; else "mission" (all together)."""
    return "release" if launch_interval_s(plan) > 0 else "mission"


def launch_time_s(plan, ap) -> float:
    """When aircraft `ap` starts its take-off, seconds after T0: the crew launches in aircraft
    order, one every launch_interval_s."""
    return launch_interval_s(plan) * int(ap.index)


def _loiter_model(plan, k_tas: float, k_isa: float) -> LoiterModel:
    """The plan's flown-radius model (planner.loiter) at the flight altitude, flown at k_tas * EAS."""
    sc = plan.scenario
    au = getattr(sc, "autopilot", None) or AutopilotSpec()
    v = float(plan.aircraft[0].airspeed_mps)
    return loiter_model(plan.aircraft[0].autopilot, alt_amsl_m=0.0, airspeed_eas_mps=v,
                        lim_bank_deg=getattr(plan, "navl1_lim_bank_deg", au.navl1_lim_bank_deg),
                        l1_period_s=getattr(plan, "navl1_period_s", au.navl1_period_s),
                        compensate=getattr(plan, "radius_compensated", au.compensate_radius),
                        wind_mps=float(_get(sc, "wind.speed_mps", 0.0)),
                        roll_limit_deg=float(au.roll_limit_deg), roll_tau_s=float(au.roll_time_constant_s)
                        ).at(eas2tas=k_isa, tas_mps=v * k_tas)


def options_from_plan(plan, *, air_temp_c: float | None = None, **overrides) -> tl.Options:
    """Builder options from the plan's scenario (wind, separation, takeoff), the true-airspeed
    factor at the flight altitude (ISA, or ISA pressure at air_temp_c when the temperature is
    known; squared for ArduPilot SITL's pitot, autopilot.sitl_pitot) and the flown-radius model
    (planner.loiter: ArduPlane's EAS2TAS^2 widening and L1 settling); then overrides."""
    sc = plan.scenario
    alt_amsl = plan.launch_alt_amsl_m + max(ap.altitude_m for ap in plan.aircraft)
    k_isa = eas2tas_isa(alt_amsl)
    k = k_isa if air_temp_c is None else eas2tas_at(alt_amsl, air_temp_c)
    if getattr(plan, "sitl_pitot", False) and plan.aircraft[0].autopilot == "ardupilot":
        k = k * k_isa
    we, wn = wind_vector_mps(float(_get(sc, "wind.speed_mps", 0.0)), float(_get(sc, "wind.from_deg", 0.0)))
    au = getattr(sc, "autopilot", None) or AutopilotSpec()
    heading = _launch_heading_deg(plan)
    loiter = _loiter_model(plan, k, k_isa)
    kw = dict(
        takeoff=bool(_get(sc, "aircraft.takeoff", True)),
        min_separation_m=float(_get(sc, "plan.min_separation_m", 50.0)),
        layer_step_m=float(_get(sc, "plan.layer_spacing_m", 0.0)) or None,
        wind_e_mps=we, wind_n_mps=wn,
        turn_radius_m=min_turn_radius_m(plan),
        eas2tas=k,
        ardupilot_radius_scale=k_isa * k_isa,
        launch_heading_deg=heading,
        departure_m=ARDUPILOT_DEPARTURE_M if heading is not None else 0.0,
        launch_turn_roll_deg=float(au.roll_limit_deg),
        roll_tau_s=float(au.roll_time_constant_s),
        loiter=loiter,
        # ArduPlane's airframe turns less efficiently the slower it flies: the loiter model's
        # turn efficiency at the true airspeed flown (planner.loiter.turn_efficiency_at)
        **({"turn_efficiency": loiter.k, "nav_dt_s": ARDUPILOT_NAV_DT_S}
           if plan.aircraft[0].autopilot == "ardupilot" else {}),
        launch_alt_amsl_m=float(plan.launch_alt_amsl_m),
        # launched one at a time: every hold long enough to phase the aircraft onto its slot
        min_hold_laps=HOLD_MIN_LAPS if launch_interval_s(plan) > 0 else 0.0,
    )
    kw.update(overrides)
    return tl.Options(**kw)


def _launch_enu(plan) -> tuple[float, float]:
    e, n, _u = geodetic2enu(plan.launch_lat_deg, plan.launch_lon_deg, plan.launch_alt_amsl_m,
                            plan.convoy_lat_deg, plan.convoy_lon_deg, plan.convoy_alt_amsl_m, earth=earth_of(plan))
    return e, n


def _sign(direction: str) -> int:
    return 1 if direction == "ccw" else -1


def _dialect(ap):
    from convoy_mav.missions import ardupilot, px4

    d = {"ardupilot": ardupilot, "px4": px4}.get(ap.autopilot)
    if d is None:
        raise MissionError(f"{ap.name}: autopilot {ap.autopilot!r}; expected 'ardupilot' or 'px4'")
    return d


# With a common launch heading, ArduPlane aircraft fly this far (metres) on it beyond the take-off
# point, to a departure waypoint at their transit altitude, before turning toward their staging
# circles (timeline._climbout): the take-off drift, the climb and the wind near the ground are
# then common to the fleet. 600 m at 22 m/s is a 27 s leg: ArduPlane's altitude slope climbs
# 70 m on it at 2.6 m/s, within TECS_CLMB_MAX (5 m/s) and the plan's 3 m/s.
ARDUPILOT_DEPARTURE_M = 600.0

# ArduPlane's navigation tick, seconds (timeline.Options.nav_dt_s)
ARDUPILOT_NAV_DT_S = 0.1

# FW_R_LIM default: the roll limit of PX4's turn after take-off (its NPFG is not L1; the L1
# capture in timeline.line_capture stands in for it)
PX4_ROLL_LIMIT_DEG = 50.0
# Launched one at a time, each aircraft holds at least this many staging laps before its planned
# release: time for the ground to phase its passes of the exit point onto its slot's beat
# (control.release: ~3 s a lap at the speed limits) whatever the crew's timing error
HOLD_MIN_LAPS = 1.5
JOIN_TRIES = 24   # join times tried per aircraft, spread over one lap before the common join
# With a common launch heading, the first join whose leg after take-off turns at most this much:
# the leg's time depends on the climb-out length as d * (1 - cos turn) (timeline._climbout), so
# large turns make the timeline depend on the least certain part of the take-off.
LAUNCH_TURN_MAX_DEG = 60.0


# What the shared departure cannot make common to the fleet, as measured on ArduPilot SITL (lab
# matrix, 2 % cells): the loiters' lap came out 0.6-0.8 % longer than timed at sea level (flown
# radius 0.7-0.9 m wider than the model's, true airspeed 0.3 % lower) and 1.2 % shorter at a
# 2,500 m field (2.4 m narrower), which moves each aircraft by that fraction of the time it
# spends on circles before the fleet's join time (its staging arc and laps, and any time on its
# protection circle before the others join: joining together, a lap error is common); and the
# turn at the departure waypoint, flown up to ~0.1 s off the L1 model in still air (5-65 deg
# turns) and more in wind. A join is chosen to minimise the sum of the two.
LAP_ERROR_FRAC = 0.008
DEPARTURE_TURN_MAX_DEG = 90.0           # beyond it L1 loses more than 2 s to the turn
TURN_ERROR_S_PER_DEG = 0.002            # still air
TURN_ERROR_S_PER_DEG_PER_WIND = 0.0017  # more per m/s of wind (the fake ArduPlane: 0.3 s at 84 deg)


def _join_cost_s(f: tl.Flight, t_join: float, opts: tl.Options) -> float:
    """Expected entry error (seconds) this flight adds of its own: its time on circles before
    the fleet's t_join (staging arc and laps, protection circle when it joins earlier) times a
    lap error, and the turn at the departure waypoint."""
    w = math.hypot(opts.wind_e_mps, opts.wind_n_mps)
    circling_s = (f.t_exit_s - f.t_arrive_s) + max(0.0, t_join - f.t_join_s)
    return LAP_ERROR_FRAC * circling_s \
        + (TURN_ERROR_S_PER_DEG + TURN_ERROR_S_PER_DEG_PER_WIND * w) * abs(f.launch_turn_deg)


def _flight(plan, ap, opts: tl.Options, t_join: float, transit_alt: float) -> tl.Flight:
    """The aircraft's flight joining its slot at t_join or up to one lap earlier: the join point
    moves round the circle with the join time, which changes the staging geometry; the first
    one with a safe exit arc wins (with a common launch heading: the first that also turns at
    most LAUNCH_TURN_MAX_DEG after take-off and reaches its layer before staging, else the one
    turning least). ArduPlanes sharing a departure leg take the join of least _join_cost_s
    within those limits instead."""
    if not (ap.autopilot == "ardupilot" and opts.departure_m > 0 and opts.takeoff
            and opts.launch_heading_deg is not None):
        return next(_flight_choices(plan, ap, opts, t_join, transit_alt))
    best, best_cost, tried, last = None, math.inf, [], None
    for j in range(JOIN_TRIES):
        if LAP_ERROR_FRAC * j * plan.lap_s / JOIN_TRIES >= best_cost:
            break           # tried in order of join time: no later one can cost less
        if best is None and len(tried) >= (2 * JOIN_TRIES) // 3:
            break           # two thirds of a lap of joins and none within the limits: enough
        f, exc = _join_candidate(plan, ap, opts, t_join, j, transit_alt)
        if f is None:
            last = exc
            continue
        tried.append(f)
        if f.climb_short_m > 0.0 or abs(f.launch_turn_deg) > DEPARTURE_TURN_MAX_DEG:
            continue
        c = _join_cost_s(f, t_join, opts)
        if c < best_cost:
            best, best_cost = f, c
    if best is not None:
        return best
    if not tried:
        raise last
    # none within the limits: as _flight_choices, the smallest turn, layer reached first
    return min(tried, key=lambda f: (f.climb_short_m > 0, round(abs(f.launch_turn_deg), 1)))


def _join_candidate(plan, ap, opts: tl.Options, t_join: float, j: int, transit_alt: float):
    """(the flight joining j / JOIN_TRIES laps before t_join, None), or (None, the MissionError)
    when it cannot reach that join; any other MissionError is raised."""
    try:
        return _flight_at(plan, ap, opts, t_join - j * plan.lap_s / JOIN_TRIES, transit_alt,
                          entries_after_s=t_join), None
    except MissionError as exc:
        if "cannot reach" not in str(exc):
            raise
        return None, exc


def _flight_choices(plan, ap, opts: tl.Options, t_join: float, transit_alt: float):
    """The flights of _flight in order of preference: every join within the turn limit (first
    the earliest tried), then the others by smallest turn. Raises the last MissionError when
    there is none."""
    last = None
    found: list[tl.Flight] = []
    good = 0
    for j in range(JOIN_TRIES):
        f, exc = _join_candidate(plan, ap, opts, t_join, j, transit_alt)
        if f is None:
            last = exc
            continue
        if f.launch_heading_deg is None or (f.climb_short_m == 0.0
                                            and abs(f.launch_turn_deg) <= LAUNCH_TURN_MAX_DEG):
            good += 1
            yield f
            if f.launch_heading_deg is None:
                return          # lined up: no turn to choose by
        else:
            found.append(f)
    if not good and not found:
        raise last
    # launched on a common heading and no join within the turn limit: the smallest turn
    yield from sorted(found, key=lambda f: (f.climb_short_m > 0, round(abs(f.launch_turn_deg), 1)))


def _flight_at(plan, ap, opts: tl.Options, t_join: float, transit_alt: float,
               entries_after_s: float) -> tl.Flight:
    if ap.radius_m < opts.turn_radius_m - 1e-6:
        raise MissionError(f"{ap.name} item NAV_LOITER_UNLIM: radius {ap.radius_m:.1f} m is below the "
                           f"aircraft's turn radius {opts.turn_radius_m:.1f} m; expected >= it")
    scale = opts.ardupilot_radius_scale if ap.autopilot == "ardupilot" else 1.0
    opts = replace(opts, radius_scale=scale)
    if opts.loiter is not None and opts.loiter.autopilot != ap.autopilot:
        opts = replace(opts, loiter=replace(opts.loiter, autopilot=ap.autopilot))
    if ap.autopilot == "px4" and opts.launch_turn_roll_deg == tl.Options.launch_turn_roll_deg:
        opts = replace(opts, launch_turn_roll_deg=PX4_ROLL_LIMIT_DEG)
    if ap.autopilot != "ardupilot" and opts.departure_m:
        opts = replace(opts, departure_m=0.0)        # PX4 missions keep their take-off item's turn
    if ap.autopilot != "ardupilot" and opts.nav_dt_s:
        opts = replace(opts, nav_dt_s=0.0)           # PX4 steers continuously (its NPFG stand-in)
    return tl.plan_flight(index=ap.index, name=ap.name, launch=_launch_enu(plan),
                          circle_center=(ap.center_e_m, ap.center_n_m),
                          circle_radius_m=_circle_cmd_m(ap),
                          direction=_sign(ap.direction), airspeed_mps=ap.airspeed_mps,
                          phase_rad=ap.phase_rad, circle_alt_m=circle_alt_m(plan, ap, transit_alt),
                          transit_alt_m=transit_alt, t_join_s=t_join, r_m=plan.sensor_radius_m,
                          opts=opts, entries_after_s=entries_after_s, t_launch_s=launch_time_s(plan, ap))


def circle_alt_m(plan, ap, transit_alt_m: float) -> float:
    """The protection circle's altitude (m above home) for this aircraft. A PX4 crew launch
    keeps each aircraft on its own hold layer on the circle too: PX4 descends a mission's height
    changes at FW_T_SINK_R_SP (2 m/s) and takes a waypoint only within NAV_FW_ALT_RAD of its
    height, so a leg that descends from the hold to the circle is flown late (PX4 SIH: 80 m down
    in a 26 s leg took 44 s, two aircraft 1.7 m apart). Level, the leg is flown as timed, and on
    the circle the aircraft are apart by layer as well as by slot; the camera sees at least the
    planned disk from higher up. ArduPlane flies the descending leg as timed (lab: every cell)."""
    if ap.autopilot == "px4" and launch_interval_s(plan) > 0 and transit_alt_m > ap.altitude_m:
        return transit_alt_m
    return ap.altitude_m


def _circle_cmd_m(ap) -> float:
    """The protection loiter's commanded radius: the plan's (flown-radius model), or for a plan
    without one the planned radius as the dialect stores it."""
    c = float(getattr(ap, "commanded_radius_m", 0.0) or 0.0)
    return c if c > 0 else _dialect(ap).commanded_radius_m(ap.radius_m)


def _circle_flown_m(ap, opts: tl.Options, cmd: float) -> float:
    if opts.loiter is not None:
        return tl.loiter_at(opts, ap.autopilot, ap.altitude_m).flown_m(cmd)
    return cmd * (opts.ardupilot_radius_scale if ap.autopilot == "ardupilot" else 1.0)


def flown_slots(plan, opts: tl.Options) -> tuple[list[float], float]:
    """Each slot's first entry into the convoy disk after t = 0 and the lap, as the aircraft fly
    them (true airspeed, flown radius, wind): the plan's entry_offset_s and lap_s with the
    autopilots' own airspeed and radius behaviour. With r >= R there is no entry: 0."""
    wind = (opts.wind_e_mps, opts.wind_n_mps)
    offs, laps = [], []
    for ap in plan.aircraft:
        tr = tl.circle_track((ap.center_e_m, ap.center_n_m), _circle_flown_m(ap, opts, _circle_cmd_m(ap)),
                             _sign(ap.direction), ap.airspeed_mps * opts.eas2tas, wind)
        e = tl.first_entries(tr, ap.phase_rad, 0.0, plan.sensor_radius_m, 1)
        offs.append(e[0] if e else 0.0)
        laps.append(tr.lap_s)
    return offs, laps[0]


def _join_time(offs: list[float], lap: float, m: int, lead_frac: float) -> tuple[float, float]:
    """(t_J, T_entry) for cycle m: aircraft 0's first entry after joining is T_entry, and every
    other aircraft's first entry follows in index order."""
    o0 = offs[0]
    rel = sorted((o - o0) % lap for o in offs)
    gap = lap - rel[-1] if len(rel) > 1 else lap       # window between the last and aircraft 0
    t_entry = o0 + m * lap
    return t_entry - lead_frac * gap, t_entry


def launch_clear_m(plan, opts: tl.Options) -> float:
    """Distance from the launch point within which separation is not judged (metres): aircraft
    leaving one launch point are not separated there by any plan; ArduPlanes launched on a common
    heading also share the path to their departure waypoint, diverging only after it."""
    if opts.launch_clear_m is not None:
        return opts.launch_clear_m
    clear = 2.0 * (opts.min_separation_m + max(ap.radius_m for ap in plan.aircraft))
    if opts.departure_m > 0 and opts.launch_heading_deg is not None and opts.takeoff \
            and any(ap.autopilot == "ardupilot" for ap in plan.aircraft):
        clear += opts.takeoff_ground_run_m + max(0.0, opts.takeoff_alt_m - 5.0) / opts.takeoff_climb_gradient \
            + opts.departure_m
    return clear


def build_fleet(plan, opts: tl.Options | None = None) -> Fleet:
    """Time every aircraft's flight; raise transit layers where tracks come too close."""
    if opts is None:
        opts = options_from_plan(plan)
    if not plan.aircraft:
        raise MissionError("plan has no aircraft; expected at least one")
    wind = (opts.wind_e_mps, opts.wind_n_mps)
    step = opts.layer_step_m or opts.min_separation_m
    # Aircraft leaving one launch point are not separated there by any plan: they launch one at
    # a time, and separation is judged once each is this far out.
    clear = launch_clear_m(plan, opts)
    same_departure = opts.departure_m > 0 and opts.launch_heading_deg is not None and opts.takeoff
    offs, lap_f = flown_slots(plan, opts)
    crew = launch_interval_s(plan) > 0
    vstep = crew_layer_step_m(plan, opts)
    # launched one at a time, each aircraft climbs to a hold layer of its own (its index above the
    # circle's altitude): holds and the legs between them are vertically separated whatever
    # moment the crew launched each one; else everyone transits at the circle altitude unless
    # the layer search below lifts one
    alt0 = {ap.name: ap.altitude_m + (ap.index * vstep if crew else 0.0) for ap in plan.aircraft}
    # the earliest cycle in which every aircraft can reach its join point
    flights = None
    m0 = 0
    for m0 in range(0, 200):
        t_join, t_entry = _join_time(offs, lap_f, m0, opts.join_lead_frac)
        if t_join <= 0:
            continue
        try:
            # the last launched first: it is the one that cannot reach an early join, and finding
            # that before laying out the others saves most of a crew plan's search
            by_launch = sorted(plan.aircraft, key=lambda ap: -launch_time_s(plan, ap))
            done = {ap.name: _flight(plan, ap, opts, t_join, alt0[ap.name]) for ap in by_launch}
            flights = [done[ap.name] for ap in plan.aircraft]
        except MissionError as exc:
            if "cannot reach" not in str(exc):
                raise
            continue
        break
    if flights is None:
        raise MissionError("no join time within 200 laps reaches every circle; check the launch position")
    # transit layers: greedy, in aircraft order, the lowest layer clearing every earlier aircraft.
    # A higher layer needs a longer climb; if it cannot make this join time, try a lap later.
    # With a shared departure (ArduPlane, common launch heading), a later cycle is also tried when
    # an aircraft would need a transit layer of its own: its climb would then differ from the
    # fleet's, which the timeline models less well than a common one.
    tries = []
    for m in range(m0, m0 + 4):
        t_join, t_entry = _join_time(offs, lap_f, m, opts.join_lead_frac)
        if m > m0:
            flights = [_flight(plan, ap, opts, t_join, alt0[ap.name]) for ap in plan.aircraft]
        warnings: list[str] = []
        layers = [ap.index if crew else 0 for ap in plan.aircraft]
        if crew:
            tries.append((0, 0, m, t_join, t_entry, list(flights), list(layers), warnings))
            break
        t_end = max(f.t_join_s for f in flights) + 5.0
        for i in range(1, len(flights)):
            for layer in range(0, opts.max_layers + 1):
                alt = plan.aircraft[i].altitude_m + layer * step
                # on the common layer, another join of the same slot may clear the others: a
                # transit layer makes this aircraft's climb its own (not common to the fleet)
                try:
                    if layer == 0 and same_departure and flights[i].climb_short_m == 0.0:
                        # lazily: each further join costs a layout search
                        cands = itertools.chain([flights[i]], (
                            c for c in itertools.islice(_flight_choices(plan, plan.aircraft[i], opts, t_join, alt),
                                                        1, None)
                            if c.climb_short_m == 0.0 and abs(c.launch_turn_deg) <= LAUNCH_TURN_MAX_DEG))
                    elif layer == 0:
                        cands = [flights[i]]
                    else:
                        cands = [_flight(plan, plan.aircraft[i], opts, t_join, alt)]
                except MissionError as exc:
                    if "cannot reach" not in str(exc):
                        raise
                    continue
                for cand in cands:
                    sep = tl.min_separation([*flights[:i], cand], wind, t_end_s=t_end, launch_clear_m=clear,
                                            pairs_with=i, before_join_only=True)
                    if sep is None or sep.min_m >= opts.min_separation_m:
                        break
                else:
                    continue
                flights[i], layers[i] = cand, layer
                break
            else:
                warnings.append(f"{plan.aircraft[i].name}: no transit layer up to {opts.max_layers} "
                                f"clears min_separation_m {opts.min_separation_m:g} m")
        odd = sum(1 for lay in layers if lay) if same_departure else 0
        tries.append((len(warnings), odd, m, t_join, t_entry, list(flights), list(layers), warnings))
        if not warnings and (not odd or m > m0):
            break       # an odd flight is worth one more cycle, not more (each costs a layout search)
    _nw, _odd, _m, t_join, t_entry, flights, layers, warnings = min(tries, key=lambda x: x[:3])
    sep = tl.min_separation(flights, wind, t_end_s=max(f.t_join_s for f in flights) + plan.lap_s,
                            launch_clear_m=clear)
    if sep is not None and sep.min_m < opts.min_separation_m:
        warnings.append(f"closest predicted approach {sep.min_m:.1f} m between {sep.pair[0]} and "
                        f"{sep.pair[1]} at t={sep.t_s:.0f} s is below min_separation_m "
                        f"{opts.min_separation_m:g} m")
    for ap, f in zip(plan.aircraft, flights):
        if f.climb_short_m > 0:
            why = ("; PX4 starts its LOITER_TIME timer only at altitude, so the hold may end a lap late"
                   if ap.autopilot == "px4" else "")
            warnings.append(f"{f.name}: reaches its staging circle {f.climb_short_m:.0f} m below its "
                            f"transit altitude and climbs there{why}")
    if len(flights) > 1 and launch_interval_s(plan) <= 0:
        # the timeline starts every aircraft at T0 from the one launch point; no plan can
        # separate them there, so say so instead of counting that as a separation
        warnings.append(f"all {len(flights)} aircraft leave one launch point at T0; separation is not "
                        f"judged within {clear:.0f} m of it: give the crew's launch cadence "
                        f"([launch] interval_s) to launch them one at a time")
    down = [(ap.name, f.transit_alt_m - f.circle_alt_m) for ap, f in zip(plan.aircraft, flights)
            if ap.autopilot == "px4" and f.transit_alt_m - f.circle_alt_m > 10.0]
    if down and launch_interval_s(plan) > 0:
        # PX4 SIH, lab README: the release legs were flown 17-36 s slower than planned, two
        # aircraft 1.7 m apart; the timeline does not yet model PX4's descent on the leg
        worst = max(down, key=lambda d: d[1])
        warnings.append(f"PX4 crew launch: {len(down)} aircraft descend on the leg from their hold to the "
                        f"circle (up to {worst[1]:.0f} m, {worst[0]}); PX4 descends at about 2 m/s and takes "
                        f"the join only at its altitude, later than planned (PX4 SIH: joined 15-36 s late, two "
                        f"aircraft 1.7 m apart): not yet safe to fly, see convoy_mav/lab/README.md")
    if abs(lap_f - plan.lap_s) > 0.01 * plan.lap_s:
        f0 = flights[0]
        warnings.append(f"flown lap {lap_f:.2f} s (true airspeed {f0.airspeed_mps:.1f} m/s, {plan.aircraft[0].autopilot} "
                        f"loiter radius {f0.circle_radius_m:.1f} m) differs from the plan's {plan.lap_s:.2f} s: "
                        f"entries {lap_f / len(plan.aircraft):.2f} s apart instead of "
                        f"{plan.lap_s / len(plan.aircraft):.2f} s")
    au = getattr(plan.scenario, "autopilot", None) or AutopilotSpec()
    err = tl.entry_error_bound_s(flights, speed_frac=au.speed_uncertainty, radius_m=au.radius_uncertainty_m,
                                 wind=wind, r_m=plan.sensor_radius_m, opts=opts)
    return Fleet(flights=tuple(flights), t_join_s=t_join, t_entry_s=t_entry, lap_s=lap_f,
                 separation=sep, transit_layers=tuple(layers), options=opts, warnings=tuple(warnings),
                 entry_error_s=err, entry_error_speed_frac=au.speed_uncertainty,
                 entry_error_radius_m=au.radius_uncertainty_m)


# --- dialect checks --------------------------------------------------------------------------

def for_timing(plan, fleet: Fleet, timing: str) -> Fleet:
    """The fleet with the entry error its timing leaves: released by the ground at each hold's
    exit E ("release"), what came before E no longer counts."""
    if timing != "release" or not fleet.entry_error_s:
        return fleet
    o = fleet.options
    return replace(fleet, entry_error_s=tl.entry_error_bound_s(
        fleet.flights, speed_frac=fleet.entry_error_speed_frac, radius_m=fleet.entry_error_radius_m,
        wind=(o.wind_e_mps, o.wind_n_mps), r_m=plan.sensor_radius_m, opts=o, from_exit=True))


def validate(items: list[MissionItem], *, dialect, name: str, opts: tl.Options) -> None:
    """Refuse what the autopilot cannot fly: MissionError naming the aircraft and the item."""
    if len(items) > opts.max_items:
        raise MissionError(f"{name}: {len(items)} mission items exceed the capacity max_items="
                           f"{opts.max_items}; expected at most {opts.max_items}")
    for k, it in enumerate(items):
        where = f"{name} item {it.seq} ({dialect.command_name(it.command)})"
        if it.seq != k:
            raise MissionError(f"{where}: seq {it.seq} at position {k}; expected {k}")
        dialect.check_item(it, where)
        if dialect.has_position(it.command) and not (dialect.HOME_SEQ == 0 and it.seq == 0):
            # take-off and landing items start or end on the ground: only the upper limit holds
            ground = it.command == dialect.NAV_TAKEOFF or it.command == getattr(dialect, "NAV_LAND", None)
            lo = 0.0 if ground else opts.min_alt_m
            if not (lo <= it.z <= opts.max_alt_m) or (it.command == dialect.NAV_TAKEOFF and it.z <= 0):
                raise MissionError(f"{where}: altitude {it.z:.1f} m is outside the limits "
                                   f"[{opts.min_alt_m:g}, {opts.max_alt_m:g}] m relative to home")


def build_missions(plan, *, timing: str = "mission", opts: tl.Options | None = None,
                   fleet: Fleet | None = None) -> tuple[Fleet, dict[str, list[MissionItem]], dict[str, dict]]:
    """Every aircraft's mission: (fleet, {name: items}, {name: {event: seq}})."""
    if timing not in TIMINGS:
        raise MissionError(f"timing {timing!r}; expected one of {', '.join(TIMINGS)}")
    if fleet is None:
        fleet = build_fleet(plan, opts)
    opts = fleet.options
    fleet = for_timing(plan, fleet, timing)
    missions: dict[str, list[MissionItem]] = {}
    seqs: dict[str, dict] = {}
    for ap, f in zip(plan.aircraft, fleet.flights):
        dialect = _dialect(ap)
        items, where = dialect.build(plan, ap, f, opts, timing=timing)
        lo, hi = _get(plan.scenario, "aircraft.min_airspeed_mps"), _get(plan.scenario, "aircraft.max_airspeed_mps")
        if (lo is not None and ap.airspeed_mps < lo) or (hi is not None and ap.airspeed_mps > hi):
            raise MissionError(f"{ap.name} item {where['speed']} (DO_CHANGE_SPEED): airspeed "
                               f"{ap.airspeed_mps:g} m/s outside [{lo}, {hi}] m/s")
        validate(items, dialect=dialect, name=ap.name, opts=opts)
        missions[ap.name] = items
        seqs[ap.name] = where
    return fleet, missions, seqs


def schedule(fleet: Fleet, seqs: dict[str, dict]) -> list[dict]:
    """Release schedule for ground-coordinated starts (form b), one entry per aircraft: start every
    mission at T0 (start_s), then at T0 + release_s set the current item to release_seq (the join
    waypoint); the aircraft is then nominally at its staging exit point (release_at_e/n_m, ENU m
    about the convoy). With form (a) files the same times are when the hold ends by itself."""
    out = []
    for f in fleet.flights:
        out.append({"name": f.name, "start_s": round(f.t_launch_s, 3), "release_s": round(f.t_exit_s, 3),
                    "release_seq": seqs[f.name]["join"], "release_at_e_m": round(f.exit[0], 2),
                    "release_at_n_m": round(f.exit[1], 2),
                    "join_s": round(f.t_join_s, 3), "first_entry_s": round(f.entry_times_s[0], 3)
                    if f.entry_times_s else None})
    return out

