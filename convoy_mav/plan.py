"""Scenario + maths -> Plan: circles in lat/lon, slots, schedule, separation, slack, warnings.

The planner works in the paper's frame (ENU metres from the convoy, angles CCW from east); this
module is the edge where that becomes lat/lon, compass headings and altitudes above home.
Altitudes: the scenario gives aircraft.altitude_m above the convoy's ground; the plan gives
altitude_m above the launch point (home), which is what relative-altitude mission items use.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from convoy_mav import geo
from convoy_mav.errors import PlanError, ScenarioError
from convoy_mav.planner import (
    DIRECTIONS,
    FleetSizing,
    ProtectionCircles,
    chord_timing,
    compass_deg_from_theta,
    coverage,
    fleet_sizing,
    fleet_sizing_times,
    footprint_radius_m,
    protection_circles,
    radius_margin,
    theta_from_compass_deg,
    turn_radius_m,
    upwind_gamma,
    wind_vector_mps,
)
from convoy_mav.planner.loiter import LoiterModel, eas2tas_isa, loiter_model, store_float_m, store_whole_m
from convoy_mav.scenario import Scenario, ground_note

MAX_FLEET = 64
# Flown-minus-commanded loiter radius seen in real ArduPlane SITL flights (data/arduplane/README.md).
ARDUPLANE_RADIUS_ERROR_M = (7.0, 18.0)
MIN_RELATIVE_ALT_M = 30.0


@dataclass(frozen=True)
class AircraftPlan:
    index: int              # 0-based slot i
    name: str               # "uav1", "uav2", ...
    sysid: int              # MAVLink system id
    autopilot: str          # "ardupilot" | "px4"
    center_lat_deg: float
    center_lon_deg: float   # loiter circle centre
    center_e_m: float
    center_n_m: float       # same, ENU metres from the convoy
    radius_m: float         # loiter radius to command (>= min turn radius)
    direction: str          # "cw" | "ccw"
    altitude_m: float       # above launch/home (relative), includes any altitude layer
    airspeed_mps: float
    phase_rad: float        # angle (ENU, CCW from east, about the circle centre) at plan time t=0
    entry_offset_s: float   # time after t=0 of this aircraft's first entry into the convoy disk
    entry_e_m: float
    entry_n_m: float
    entry_lat_deg: float
    entry_lon_deg: float
    entry_heading_deg: float  # compass heading at entry (clockwise from north)
    layer: int = 0            # altitude layer index (0 = base altitude)
    altitude_amsl_m: float = 0.0
    dwell_s: float = 0.0      # time inside the convoy disk per lap
    # The loiter item's radius as the autopilot stores it, chosen so that the circle the
    # autopilot really flies (planner.loiter) is radius_m (+ the plan's radius_target_offset_m);
    # and the radius that model expects it to fly. 0: not modelled (older plan files).
    commanded_radius_m: float = 0.0
    expected_flown_radius_m: float = 0.0


@dataclass(frozen=True)
class WindReport:
    """Dwell and N for the chosen (upwind) chord placement against wind-blind alternatives."""

    speed_mps: float
    from_deg: float
    chosen_center_bearing_deg: float
    chosen_dwell_s: float
    chosen_n: int
    lap_s: float
    worst_center_bearing_deg: float       # chord flown downwind: what a wind-blind plan risks
    worst_dwell_s: float
    worst_n: int
    still_air_dwell_s: float              # same R, no wind
    still_air_lap_s: float
    still_air_n: int                      # eq. 24 with the same R: what a wind-blind plan flies
    blind_worst_covered_fraction: float   # that many aircraft, chord downwind, in this wind
    blind_best_covered_fraction: float    # that many aircraft, chord upwind
    still_air_turn_radius_m: float | None  # R sized for V alone (too tight for V + W)


@dataclass(frozen=True)
class Plan:
    scenario: Scenario
    convoy_lat_deg: float
    convoy_lon_deg: float
    convoy_alt_amsl_m: float
    launch_lat_deg: float
    launch_lon_deg: float
    launch_alt_amsl_m: float
    turn_radius_m: float     # R used (the circle radius)
    sensor_radius_m: float   # r
    n_required: int
    n_aircraft: int
    lap_s: float             # time of one lap of the circle (wind-aware)
    dwell_s: float           # time inside the convoy disk per lap (shortest over aircraft)
    covered_fraction: float  # expected, 0..1
    handoff_slack_s: float   # timing error each handoff tolerates (< 0: gap; inf: one circle covers)
    aircraft: tuple[AircraftPlan, ...]
    warnings: tuple[str, ...]
    # --- more detail ---
    layout: str = "shared"
    direction: str = "ccw"
    center_dist_m: float = 0.0            # circle centre to convoy, sqrt(R^2 - r^2) (0 when r >= R)
    center_bearing_deg: float = 0.0       # compass bearing convoy -> (first) circle centre
    min_turn_radius_m: float = 0.0        # from max groundspeed and bank, plus tracking margin
    gap_s: float = 0.0                    # length of each coverage gap (0 when continuous)
    handoff_margin_s: float = 0.0         # asked for in the scenario
    min_separation_m: float = math.inf    # achieved smallest 3-D distance between aircraft
    radius_error_min_m: float | None = None  # flown radius R+delta still covering: delta range
    radius_error_max_m: float | None = None
    radius_error_margin_min_m: float | None = None  # same, keeping handoff_margin_s of slack
    radius_error_margin_max_m: float | None = None
    fleet: FleetSizing | None = None
    wind: WindReport | None = None
    # Flown-radius model (planner.loiter) the commanded radii come from
    radius_compensated: bool = False
    radius_target_offset_m: float = 0.0   # flown circle aimed this much off R (inside the margin)
    radius_uncertainty_m: float = 0.0     # model error the offset allows for
    loiter_eas2tas: float = 1.0           # autopilot EAS2TAS at the circle altitude (ISA)
    loiter_tas_mps: float = 0.0           # true airspeed flown on the circle
    navl1_lim_bank_deg: float = 0.0       # the vehicle parameters the model used
    navl1_period_s: float = 15.0
    sitl_pitot: bool = False
    sitl_earth: bool = False              # laid out on ArduPilot SITL's sphere (geo "ardupilot")
    roll_limit_deg: float = 45.0          # ROLL_LIMIT_DEG, RLL2SRV_TCONST: where a loiter lies in wind
    roll_time_constant_s: float = 0.5
    loiter_note: str = ""                 # commanded vs expected-flown radius, said in `plan`
    # where convoy_alt_amsl_m came from: "convoy.ground_alt_m" (given), or when not given the
    # launch ground: "launch.alt_amsl_m", "default" (0 m, no launch altitude either) or
    # "vehicles' home" (the dry run planned again with the vehicles' home altitude)
    convoy_ground_from: str = "convoy.ground_alt_m"
    # the crew's launch: one runway heading for every aircraft (compass deg) and where it came
    # from ("launch.heading_deg", or the plan's pick when the scenario gives none: into the wind,
    # toward the convoy), and the cadence (aircraft k takes off k * interval after the first)
    launch_heading_deg: float | None = None
    launch_heading_from: str = "launch.heading_deg"
    launch_interval_s: float = 0.0

    @property
    def convoy_ground_note(self) -> str:
        """How the convoy's ground was chosen, in words ("" when the scenario gave it)."""
        return ground_note(self.convoy_ground_from)

    @property
    def continuous(self) -> bool:
        return self.handoff_slack_s >= 0

    def to_dict(self) -> dict:
        """JSON-ready dict (infinities become null), with the scenario as read."""
        d = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "scenario":
                continue
            d[f.name] = _jsonable(v)
        d["continuous"] = self.continuous
        d["scenario_source"] = self.scenario.source
        d["scenario"] = self.scenario.to_dict()
        return d


def _jsonable(v):
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return {f.name: _jsonable(getattr(v, f.name)) for f in dataclasses.fields(v)}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    return v


def _range_m(lo_hi: tuple[float, float]) -> str:
    """[min, max] as the scenario writes it (not a Python tuple)."""
    return f"[{lo_hi[0]:g}, {lo_hi[1]:g}]"


def _bearing_deg(gamma_rad: float) -> float:
    return compass_deg_from_theta(gamma_rad)


def tas_factor(sc: Scenario, alt_amsl_m: float | None = None) -> float:
    """True airspeed flown / airspeed commanded at the circle altitude (ISA; ArduPilot SITL's
    pitot artifact squares it, planner.loiter)."""
    h = sc.convoy.ground_alt_m + sc.aircraft.altitude_m if alt_amsl_m is None else alt_amsl_m
    k = eas2tas_isa(h)
    return k * k if (sc.autopilot.sitl_pitot and sc.aircraft.autopilot == "ardupilot") else k


def loiter_model_for(sc: Scenario, alt_amsl_m: float) -> LoiterModel:
    """The flown-radius model of the scenario's autopilot at a loiter altitude (m AMSL)."""
    au, ac = sc.autopilot, sc.aircraft
    return loiter_model(ac.autopilot, alt_amsl_m=alt_amsl_m, airspeed_eas_mps=ac.airspeed_mps,
                        lim_bank_deg=au.navl1_lim_bank_deg, l1_period_s=au.navl1_period_s,
                        sitl_pitot=au.sitl_pitot, compensate=au.compensate_radius,
                        wind_mps=sc.wind.speed_mps, roll_limit_deg=au.roll_limit_deg,
                        roll_tau_s=au.roll_time_constant_s)


def resolve_radii(sc: Scenario) -> tuple[float, float, float | None]:
    """(R used, r, minimum R from speed and bank or None) for a scenario.

    The minimum turn radius is the bank-limited one at the fastest TRUE airspeed at the circle
    altitude plus the wind (R = V^2 / (g tan bank)): at altitude the same commanded airspeed is
    flown faster (EAS2TAS), and the turn widens with it."""
    ac = sc.aircraft
    v_fast = max(ac.airspeed_mps, ac.max_airspeed_mps or 0.0) * tas_factor(sc)
    r_min = None
    if ac.max_bank_deg is not None:
        # Holding a ground circle needs the bank for the fastest groundspeed, V + W.
        r_min = turn_radius_m(v_fast + sc.wind.speed_mps, ac.max_bank_deg) + ac.tracking_margin_m
    if ac.turn_radius_m is not None:
        R = ac.turn_radius_m
        if r_min is not None and R < r_min - 1e-9:
            raise ScenarioError("aircraft.turn_radius_m",
                                f"{R:g} m is below the {r_min:.1f} m needed for groundspeed "
                                f"{v_fast + sc.wind.speed_mps:g} m/s at max_bank_deg {ac.max_bank_deg:g} "
                                f"plus tracking_margin_m {ac.tracking_margin_m:g}")
    else:
        R = r_min
    if sc.sensor.radius_m is not None:
        r = sc.sensor.radius_m
    else:
        r = footprint_radius_m(ac.altitude_m, sc.sensor.fov_deg)
    return R, r, r_min


def _sized(sc: Scenario, r: float, R: float, gamma: float, we: float, wn: float) -> tuple[int, FleetSizing]:
    """Smallest N meeting the handoff margin (and the flown-radius error range if asked)."""
    ac, pl = sc.aircraft, sc.plan
    V = ac.airspeed_mps * tas_factor(sc)     # flown as true airspeed: laps, dwells and wind effects
    turn = DIRECTIONS[pl.direction]
    if r >= R:
        return 1, fleet_sizing_times(2 * math.pi * R / V, math.inf)
    ct = chord_timing(R, math.sqrt(R * R - r * r), r, gamma, turn, V, we, wn)
    try:
        fs = fleet_sizing_times(ct.lap_s, ct.dwell_s, pl.handoff_margin_s)   # eq. 24, in time
    except ValueError as exc:
        raise ScenarioError("plan.handoff_margin_s", str(exc)) from None
    n = fs.n
    if pl.flown_radius_error_m is not None and pl.flown_radius_error_m[0] < -0.5 * R:
        raise ScenarioError("plan.flown_radius_error_m", f"min {pl.flown_radius_error_m[0]:g} m is beyond "
                            f"-R/2 = {-0.5 * R:.1f} m; expected a tracking error, not a different circle")
    if n > MAX_FLEET:
        raise PlanError(f"plan.handoff_margin_s = {pl.handoff_margin_s:g} s needs {n} aircraft (at most "
                        f"{MAX_FLEET}): no fleet of up to {MAX_FLEET} aircraft gives each handoff that "
                        f"much slack with a dwell of {ct.dwell_s:.2f} s per {ct.lap_s:.2f} s lap")
    while True:
        pc = protection_circles(r, R, n, airspeed_mps=V, direction=pl.direction, layout=pl.layout,
                                gamma_rad=gamma, wind_e_mps=we, wind_n_mps=wn, separation_samples=0)
        ok = pc.slack_s >= pl.handoff_margin_s - 1e-9 * pc.lap_s
        if ok and pl.flown_radius_error_m is not None:
            # the handoff margin must survive the radius error too: a wider flown circle
            # shortens every dwell, and the timing error still has to fit in what is left
            m = radius_margin(pc, airspeed_mps=V, wind_e_mps=we, wind_n_mps=wn,
                              min_slack_s=pl.handoff_margin_s)
            lo, hi = pl.flown_radius_error_m
            ok = m.delta_min_m is not None and m.delta_min_m <= lo + 1e-6 and m.delta_max_m >= hi - 1e-6
        if ok:
            return n, fs
        n += 1
        if n > MAX_FLEET:
            raise PlanError(f"no fleet of up to {MAX_FLEET} aircraft meets plan.handoff_margin_s = "
                            f"{pl.handoff_margin_s:g} s and plan.flown_radius_error_m = "
                            f"{_range_m(pl.flown_radius_error_m)} with r = {r:.1f} m, R = {R:.1f} m")


def make_plan(sc: Scenario) -> Plan:
    """Combine a validated scenario with the paper's maths into a Plan."""
    ac, pl, wi = sc.aircraft, sc.plan, sc.wind
    V_eas = ac.airspeed_mps                  # commanded (the missions' airspeed)
    V = V_eas * tas_factor(sc)               # flown: every time, dwell and wind effect uses it
    R, r, r_min = resolve_radii(sc)
    turn = DIRECTIONS[pl.direction]
    we, wn = wind_vector_mps(wi.speed_mps, wi.from_deg)
    warnings: list[str] = []
    au = sc.autopilot
    circle_amsl = sc.convoy.ground_alt_m + ac.altitude_m
    model0 = loiter_model_for(sc, circle_amsl)
    floor = model0.min_flown_m()
    if floor > R + 1e-6 and ac.turn_radius_m is None:
        # NAVL1_LIM_BANK: ArduPlane flies no loiter tighter than V^2/(g tan LIM_BANK) EAS2TAS^2
        warnings.append(f"NAVL1_LIM_BANK {au.navl1_lim_bank_deg:g} deg: ArduPlane flies no circle tighter than "
                        f"{floor:.1f} m at {circle_amsl:.0f} m AMSL; planned for that circle instead of "
                        f"{R:.1f} m (set NAVL1_LIM_BANK = 0 on the vehicles to fly the tighter one)")
        R = floor
        r_min = max(r_min or 0.0, floor)

    # Where the circle centre sits, seen from the convoy (ENU angle gamma).
    earth = geo.earth_of(au)
    if au.sitl_earth:
        # positions differ from WGS-84 by up to 0.34 % of their distance from the convoy
        warnings.append("laid out on ArduPilot SITL's flat-sphere world ([autopilot] sitl_earth): for SITL "
                        "vehicles only; plan again without it for real aircraft (upload refuses them this plan)")
    lau_e, lau_n, _ = geo.geodetic2enu(sc.launch.lat_deg, sc.launch.lon_deg, sc.launch.alt_amsl_m,
                                       sc.convoy.lat_deg, sc.convoy.lon_deg, sc.convoy.ground_alt_m, earth=earth)
    if pl.center_bearing_deg is not None:
        gamma = theta_from_compass_deg(pl.center_bearing_deg)
    elif wi.speed_mps > 0:
        gamma = upwind_gamma(turn, wi.from_deg)   # inside arc flown into the wind
    elif math.hypot(lau_e, lau_n) > 1.0:
        gamma = math.atan2(lau_n, lau_e)          # circle on the launch side: shorter transit
    else:
        gamma = math.pi / 2

    heading, heading_from = runway_heading(sc, lau_e, lau_n)
    n_req, fs = _sized(sc, r, R, gamma, we, wn)
    k = ac.count
    pc: ProtectionCircles = protection_circles(
        r, R, k, airspeed_mps=V, direction=pl.direction, layout=pl.layout, gamma_rad=gamma,
        wind_e_mps=we, wind_n_mps=wn, layer_spacing_m=pl.layer_spacing_m)
    wide = r >= R
    if wide:
        warnings.append(f"sensor radius {r:.1f} m >= turn radius {R:.1f} m: one aircraft on a circle "
                        f"centred on the convoy covers it continuously"
                        + (f"; the other {k - 1} are spares on the same circle" if k > 1 else ""))
    if not wide and pc.slack_s < 0:
        warnings.append(f"too few aircraft: {k} of the {n_req} needed; expected coverage "
                        f"{100 * pc.covered_fraction:.1f}% with a gap of {pc.gap_s:.1f} s every "
                        f"{pc.lap_s / k:.1f} s")
    elif k < n_req:
        why = []
        if pc.slack_s < pl.handoff_margin_s - 1e-9:
            why.append(f"handoff slack {pc.slack_s:.2f} s is below plan.handoff_margin_s {pl.handoff_margin_s:g} s")
        if pl.flown_radius_error_m is not None:
            why.append(f"plan.flown_radius_error_m = {_range_m(pl.flown_radius_error_m)} may not be met")
        warnings.append(f"too few aircraft for the margins asked: {k} of the {n_req} needed; they cover "
                        f"continuously at the commanded radius but " + "; ".join(why or ["with less margin"]))

    if pl.layout == "shared" and k > 1 and pc.min_separation_m < pl.min_separation_m:
        warnings.append(f"aircraft on the shared circle come within {pc.min_separation_m:.1f} m of each "
                        f"other, below plan.min_separation_m {pl.min_separation_m:g} m; use layout = "
                        f"\"rotated\" with altitude layers, or fewer aircraft")
    elif pl.layout == "rotated" and k > 1 and pc.min_separation_m < pl.min_separation_m:
        warnings.append(f"rotated circles bring aircraft within {pc.min_separation_m:.1f} m (3-D), below "
                        f"plan.min_separation_m {pl.min_separation_m:g} m; raise plan.layer_spacing_m")

    margin = radius_margin(pc, airspeed_mps=V, wind_e_mps=we, wind_n_mps=wn)
    margin_s = (radius_margin(pc, airspeed_mps=V, wind_e_mps=we, wind_n_mps=wn, min_slack_s=pl.handoff_margin_s)
                if pl.handoff_margin_s > 0 else margin)
    if (ac.autopilot == "ardupilot" and margin.delta_max_m is not None and not wide
            and margin.delta_max_m < ARDUPLANE_RADIUS_ERROR_M[1]):
        warnings.append(f"coverage holds only while the flown radius is within {margin.delta_min_m:+.1f} "
                        f"to {margin.delta_max_m:+.1f} m of the commanded {R:.1f} m; ArduPlane SITL "
                        f"flew loiters {ARDUPLANE_RADIUS_ERROR_M[0]:g}-{ARDUPLANE_RADIUS_ERROR_M[1]:g} m "
                        f"wider than commanded: set plan.flown_radius_error_m = [0, 18] to size for it")

    wind_report = _wind_report(sc, r, R, gamma, we, wn, n_req) if (wi.speed_mps > 0 and not wide) else None
    if wind_report is not None and pl.center_bearing_deg is not None:
        up = chord_timing(R, pc.center_dist_m, r, upwind_gamma(turn, wi.from_deg), turn, V, we, wn).dwell_s
        if wind_report.chosen_dwell_s < 0.99 * up:
            warnings.append(f"plan.center_bearing_deg {pl.center_bearing_deg:g} puts the inside arc off the "
                            f"wind: dwell {wind_report.chosen_dwell_s:.2f} s against {up:.2f} s with the "
                            f"centre at bearing {_bearing_deg(upwind_gamma(turn, wi.from_deg)):.1f} deg")
    if wind_report is not None and wind_report.blind_worst_covered_fraction < 1.0:
        warnings.append(f"in this wind a wind-blind plan ({wind_report.still_air_n} aircraft, eq. 24) "
                        f"would cover only {100 * wind_report.blind_worst_covered_fraction:.1f}% if its "
                        f"chord fell downwind; this plan sizes N from the dwell times in this wind")

    # The circle the autopilot flies: command the radius whose flown circle is R + offset; the
    # offset keeps the model's uncertainty inside the coverage margin (lo..hi metres of R).
    offset = 0.0
    lo, hi = margin.delta_min_m, margin.delta_max_m
    u = au.radius_uncertainty_m
    if au.compensate_radius and not wide and lo is not None and hi is not None:
        a, b = lo + u, hi - u
        offset = min(max(0.0, a), b) if a <= b else 0.5 * (lo + hi)
        offset = max(-u, min(u, offset))
    store = store_whole_m if ac.autopilot == "ardupilot" else store_float_m
    cmd0 = model0.command_for(R + offset, store)
    flown0 = model0.flown_m(cmd0)
    if ac.autopilot == "ardupilot":
        widen = (f"ArduPlane flies it {flown0:.1f} m at {circle_amsl:.0f} m AMSL (EAS2TAS^2 "
                 f"{model0.eas2tas ** 2:.3f}, L1 +{model0.settled_m(model0.aim_m(cmd0)) - model0.aim_m(cmd0):.1f} m)")
        if not au.compensate_radius:
            warnings.append(f"radius compensation off (autopilot.compensate_radius = false): loiters command "
                            f"{cmd0:g} m and {widen}, {flown0 - R:+.1f} m from the planned {R:.1f} m")
    note = ""
    if ac.autopilot == "ardupilot" and au.compensate_radius:
        below = (f" (below the {r_min:.1f} m turn radius at max_bank_deg {ac.max_bank_deg:g} as a number; "
                 f"ArduPlane widens it)" if r_min is not None and cmd0 < r_min - 1e-6 else "")
        note = (f"loiters command {cmd0:g} m{below}: {widen}; planned {R:.1f} m"
                + (f" {offset:+.1f} m (inside the coverage margin with +-{u:g} m of model error)" if offset else ""))
    elif ac.autopilot != "ardupilot":
        note = f"loiters command {cmd0:g} m; PX4 flies the commanded circle (planned {R:.1f} m)"

    # Geodesy at the edge: ENU about the convoy (its ground) -> lat/lon.
    lat0, lon0, h0 = sc.convoy.lat_deg, sc.convoy.lon_deg, sc.convoy.ground_alt_m
    planes = []
    for s, sysid in zip(pc.slots, ac.sysids):
        clat, clon, _ = geo.enu2geodetic(s.center_e_m, s.center_n_m, 0.0, lat0, lon0, h0, earth=earth)
        elat, elon, _ = geo.enu2geodetic(s.entry_e_m, s.entry_n_m, 0.0, lat0, lon0, h0, earth=earth)
        amsl = h0 + ac.altitude_m + s.layer * pl.layer_spacing_m
        rel = amsl - sc.launch.alt_amsl_m
        mod = loiter_model_for(sc, amsl)
        cmd = mod.command_for(R + offset, store)
        planes.append(AircraftPlan(
            index=s.index, name=f"uav{s.index + 1}", sysid=sysid, autopilot=ac.autopilot,
            center_lat_deg=clat, center_lon_deg=clon, center_e_m=s.center_e_m, center_n_m=s.center_n_m,
            radius_m=R, direction=s.direction, altitude_m=rel, airspeed_mps=V_eas, phase_rad=s.phase_rad,
            entry_offset_s=s.entry_offset_s, entry_e_m=s.entry_e_m, entry_n_m=s.entry_n_m,
            entry_lat_deg=elat, entry_lon_deg=elon,
            entry_heading_deg=compass_deg_from_theta(s.entry_theta_rad),
            layer=s.layer, altitude_amsl_m=amsl, dwell_s=s.dwell_s,
            commanded_radius_m=cmd, expected_flown_radius_m=mod.flown_m(cmd)))
    low = min(p.altitude_m for p in planes)
    if low <= 0:
        raise ScenarioError("aircraft.altitude_m", f"{ac.altitude_m:g} m above the convoy's ground "
                            f"({h0:.1f} m AMSL, {sc.convoy.ground_from}) puts the aircraft {low:.1f} m relative "
                            f"to the launch point ({sc.launch.alt_amsl_m:.1f} m AMSL); expected above it")
    if low < MIN_RELATIVE_ALT_M:
        warnings.append(f"aircraft fly only {low:.1f} m above the launch point")
    if pl.layout == "rotated" and sc.sensor.fov_deg is not None and k > 1:
        warnings.append("sensor radius is computed at the lowest layer; higher layers see a wider footprint")
    dist = math.hypot(lau_e, lau_n)
    if dist > 20000:
        warnings.append(f"launch point is {dist / 1000:.1f} km from the convoy")

    return Plan(
        scenario=sc,
        convoy_lat_deg=lat0, convoy_lon_deg=lon0, convoy_alt_amsl_m=h0,
        launch_lat_deg=sc.launch.lat_deg, launch_lon_deg=sc.launch.lon_deg,
        launch_alt_amsl_m=sc.launch.alt_amsl_m,
        turn_radius_m=R, sensor_radius_m=r, n_required=n_req, n_aircraft=k,
        lap_s=pc.lap_s, dwell_s=pc.dwell_s, covered_fraction=pc.covered_fraction,
        handoff_slack_s=pc.slack_s, aircraft=tuple(planes), warnings=tuple(warnings),
        layout=pc.layout, direction=pl.direction, center_dist_m=pc.center_dist_m,
        center_bearing_deg=_bearing_deg(gamma), min_turn_radius_m=r_min if r_min is not None else R,
        gap_s=pc.gap_s, handoff_margin_s=pl.handoff_margin_s, min_separation_m=pc.min_separation_m,
        radius_error_min_m=margin.delta_min_m, radius_error_max_m=margin.delta_max_m,
        radius_error_margin_min_m=margin_s.delta_min_m, radius_error_margin_max_m=margin_s.delta_max_m,
        fleet=fs, wind=wind_report,
        radius_compensated=au.compensate_radius, radius_target_offset_m=offset, radius_uncertainty_m=u,
        loiter_eas2tas=model0.eas2tas, loiter_tas_mps=model0.tas_mps,
        navl1_lim_bank_deg=au.navl1_lim_bank_deg, navl1_period_s=au.navl1_period_s, sitl_pitot=au.sitl_pitot,
        sitl_earth=au.sitl_earth, roll_limit_deg=au.roll_limit_deg, roll_time_constant_s=au.roll_time_constant_s,
        loiter_note=note, convoy_ground_from=sc.convoy.ground_from,
        launch_heading_deg=heading, launch_heading_from=heading_from,
        launch_interval_s=float(sc.launch.interval_s))


# below this the wind does not choose the runway (m/s)
RUNWAY_WIND_MIN_MPS = 2.0


def runway_heading(sc: Scenario, launch_e_m: float, launch_n_m: float) -> tuple[float, str]:
    """The one heading every aircraft is launched on (compass degrees) and why: the scenario's
    [launch] heading_deg; else into the wind (from 2 m/s); else toward the convoy (whole degrees).
    ArduPlane climbs out on the heading it faces, so the crew must be told it (`plan` says it)."""
    if sc.launch.heading_deg is not None:
        return float(sc.launch.heading_deg) % 360.0, "launch.heading_deg"
    if sc.wind.speed_mps >= RUNWAY_WIND_MIN_MPS:
        return float(round(sc.wind.from_deg)) % 360.0, "into the wind (no [launch] heading_deg)"
    if math.hypot(launch_e_m, launch_n_m) > 1.0:
        return float(round(_bearing_deg(math.atan2(-launch_n_m, -launch_e_m)))) % 360.0, \
            "toward the convoy (no [launch] heading_deg)"
    return 0.0, "north (no [launch] heading_deg; launched at the convoy)"


def _wind_report(sc: Scenario, r: float, R: float, gamma: float, we: float, wn: float, n_req: int) -> WindReport:
    ac, pl, wi = sc.aircraft, sc.plan, sc.wind
    k = tas_factor(sc)
    V = ac.airspeed_mps * k
    turn = DIRECTIONS[pl.direction]
    d = math.sqrt(R * R - r * r)
    best = chord_timing(R, d, r, gamma, turn, V, we, wn)
    worst_gamma = upwind_gamma(turn, wi.from_deg) + math.pi     # inside arc flown downwind
    worst = chord_timing(R, d, r, worst_gamma, turn, V, we, wn)
    still = fleet_sizing(r, R, speed_mps=V)
    margin_s = pl.handoff_margin_s
    # A wind-blind plan: the same circle, N from eq. 24, the chord wherever it happens to fall.
    nb = still.n
    blind_worst = coverage(nb, worst.lap_s, worst.dwell_s).covered_fraction
    blind_best = coverage(nb, best.lap_s, best.dwell_s).covered_fraction
    r_still = None
    if ac.max_bank_deg is not None:
        r_still = turn_radius_m(max(V, (ac.max_airspeed_mps or 0.0) * k), ac.max_bank_deg) + ac.tracking_margin_m
    return WindReport(
        speed_mps=wi.speed_mps, from_deg=wi.from_deg,
        chosen_center_bearing_deg=_bearing_deg(gamma), chosen_dwell_s=best.dwell_s,
        chosen_n=fleet_sizing_times(best.lap_s, best.dwell_s, margin_s).n, lap_s=best.lap_s,
        worst_center_bearing_deg=_bearing_deg(worst_gamma), worst_dwell_s=worst.dwell_s,
        worst_n=fleet_sizing_times(worst.lap_s, worst.dwell_s, margin_s).n if margin_s < worst.dwell_s else MAX_FLEET,
        still_air_dwell_s=still.dwell_s, still_air_lap_s=still.lap_s, still_air_n=nb,
        blind_worst_covered_fraction=blind_worst, blind_best_covered_fraction=blind_best,
        still_air_turn_radius_m=r_still)
