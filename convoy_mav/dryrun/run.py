"""The dry run: plan -> export -> upload -> start -> fly -> measure, on simulated vehicles.

It uses the same code a user runs against real aircraft: `export.write_plan_dir`, then
`link.upload.upload_fleet` and `control.fleet.start_fleet` over real MAVLink sockets. The vehicles
are either a `sim.fleet.Fleet` of fake ArduPilot/PX4 vehicles it starts on 127.0.0.1 (sharing no
objects with the ground side), or vehicles the user already runs (`connect`: ArduPilot's or
PX4's SITL, hardware in the loop), which it never starts or configures: it waits until they are
ready to arm (GPS fix, home, pre-arm checks), arms them normally, and flies them. Coverage is
measured from the telemetry the ground station received (recorded as a .tlog in vehicle time),
not from any simulator's state.
"""

from __future__ import annotations

import dataclasses

import io
import math
import shutil
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from convoy_mav.errors import PlanError
from convoy_mav.fileio import atomic_replace_dir
from convoy_mav.scenario import GROUND_GIVEN, GROUND_VEHICLES, ground_note

PLAN_SUBDIR = "plan"
TLOG_NAME = "telemetry.tlog"


@dataclass(frozen=True)
class DryRunOptions:
    """How the dry run is flown. Times in simulated (vehicle) seconds."""

    speedup: float = 25.0            # simulated seconds per wall second
    laps: float = 4.0                # length of the coverage window, in laps of the circle
    settle_laps: float = 1.0         # laps after the last aircraft's first entry before the window:
                                     # joining and phase capture are a transient, reported apart
    position_hz: float = 5.0         # position telemetry asked for, per vehicle second
    phase_horizon_laps: float = 0.5  # keep-phase time constant: a phase error decays as exp(-t/(this*lap))
    loss: float = 0.0                # packet loss on every link, 0..1 (both directions)
    duplicate: float = 0.0
    reorder: float = 0.0
    backend: str = "pymavlink"
    keep_phase: bool = True
    timing: str = "mission"          # "mission" (holds in the mission) | "release" (ground releases)
    seed: int = 0
    late_s: dict[str, float] = field(default_factory=dict)   # start these aircraft late (rehearsal)
    # taken out this long after T0: the fake fleet's go silent for good; --connect: the user takes
    # them out (e.g. stops the SITL), and both are judged as the paper allows for those left
    lose_s: dict[str, float] = field(default_factory=dict)
    connect: tuple[str, ...] = ()    # vehicles the user runs (connection strings); () = fake fleet
    start: str = "scheduled"         # "scheduled" (this tool's start) | "common" (all to AUTO at once)
    ready_timeout_s: float = 300.0   # wall seconds to wait for --connect vehicles to be ready to arm
    sim_params: dict[str, float] = field(default_factory=dict)   # fake fleet: parameters at boot
    land: bool = False               # after the window, land every aircraft (control.land), reported
    land_interval_s: float | None = None   # between two landings (None: the plan's crew interval)
    watch_s: float | None = None     # the watch to rehearse instead of the scenario's [plan] watch_s

    def check(self) -> None:
        if not (self.speedup > 0 and math.isfinite(self.speedup)):
            raise PlanError(f"--speedup: {self.speedup}; expected a finite factor > 0")
        if not self.laps > 0:
            raise PlanError(f"--laps: {self.laps}; expected > 0")
        if not self.settle_laps >= 0:
            raise PlanError(f"--settle-laps: {self.settle_laps}; expected >= 0")
        if not 0 < self.position_hz <= 50:
            raise PlanError(f"position_hz: {self.position_hz}; expected 0 < rate <= 50 per vehicle second")
        for name, p in (("--loss", self.loss), ("--duplicate", self.duplicate), ("--reorder", self.reorder)):
            if not 0.0 <= p < 1.0:
                raise PlanError(f"{name}: {p}; expected a probability in [0, 1)")
        if self.timing not in ("mission", "release"):
            raise PlanError(f"--timing: {self.timing!r}; expected 'mission' or 'release'")
        if self.start not in ("scheduled", "common"):
            raise PlanError(f"--start: {self.start!r}; expected 'scheduled' or 'common'")
        if self.start == "common" and self.timing != "mission":
            raise PlanError("--start common flies the missions' own timing; it needs --timing mission")
        if self.start == "common" and self.late_s:
            raise PlanError("--late: needs the scheduled start (--start common starts all at one instant)")
        if self.watch_s is not None and not (self.watch_s > 0 and math.isfinite(self.watch_s)):
            raise PlanError(f"--watch-s: {self.watch_s}; expected seconds > 0")
        if self.lose_s and self.start != "scheduled":
            raise PlanError("--lose: needs the scheduled start (start finds the aircraft lost and re-spaces the rest)")
        if self.connect and self.sim_params:
            raise PlanError("--sim-param: sets parameters of the fake fleet; not available with --connect")
        if self.connect and (self.loss or self.duplicate or self.reorder):
            raise PlanError("--loss/--duplicate/--reorder: degrade the simulated links of the fake fleet; "
                            "not available with --connect")

    @property
    def keep_phase_effective(self) -> bool:
        """Phase keeping is this tool's in-flight correction: never part of a common start."""
        return self.keep_phase and self.start == "scheduled"


# laps a late aircraft may hold beyond the whole laps of its delay to phase onto its beat
# (control.release: up to 4; ~1-3 on ArduPlane SITL and the fake)
LATE_PHASING_LAPS = 3
# laps from an aircraft found lost to the window of the fleet re-spaced without it: coverage is
# whole again within one (continuous_from_s says when), the spacing settles in two on a quiet host
# (a 2.1 s move at the airspeed limits; CI: entries 5.4 s apart for 6.4 a lap after) and not
# always in two on a loaded one (CI rehearsal at -n 4: 5.2 s two laps after); three
RESPACE_LAPS = 3.0


def _window(plan_doc: dict, laps: float, settle_laps: float,
            late_s: dict[str, float] | None = None, lose_s: dict[str, float] | None = None,
            speedup: float = 1.0) -> tuple[float, float]:
    """Steady coverage window in plan time (s after T0): `settle_laps` laps after every aircraft
    has made its first planned entry, for `laps` laps (laps the aircraft really fly). An aircraft
    launched late (`late_s`) is released by position whole laps later: its first entry is taken
    that many laps, plus LATE_PHASING_LAPS, later, so the window is the fleet's once it has joined.
    An aircraft lost (`lose_s`, after T0): the window opens RESPACE_LAPS after start can have found
    it (silent a quarter lap, and LOST_WALL_S of wall: 25 vehicle s at 25x), the others re-spaced."""
    # the fleet's first sorties: a relief (missions.relief_sorties) enters a slot already flown
    reliefs = {a["name"] for a in plan_doc.get("aircraft", []) if a.get("relieves")}
    rows = [r for r in plan_doc.get("schedule", []) if r.get("first_entry_s") is not None
            and r.get("name") not in reliefs]
    if not rows:
        raise PlanError("plan.json: no first_entry_s in the schedule; cannot place the coverage window")
    from convoy_mav.dryrun.report import flown_lap_s

    lap = flown_lap_s(plan_doc)
    late_s = late_s or {}
    firsts = [r["first_entry_s"] + ((math.ceil(late_s[r["name"]] / lap) + LATE_PHASING_LAPS) * lap
                                    if late_s.get(r.get("name"), 0) > 0 else 0.0) for r in rows]
    t_from = max(firsts) + settle_laps * lap
    if lose_s:
        from convoy_mav.control.fleet import LOST_WALL_S

        found_s = max(5.0, 0.25 * lap, LOST_WALL_S * speedup)
        t_from = max(t_from, max(lose_s.values()) + found_s + RESPACE_LAPS * lap)
    relief = plan_doc.get("relief") or {}
    if reliefs and relief.get("watch_end_s"):
        # a watch with reliefs in flight: the whole watch the plan keeps, every swap inside it
        relieved = {a.get("relieves") for a in plan_doc["aircraft"]}
        leaves = [float(x["leave_s"]) for x in relief.get("sorties") or []
                  if x.get("name") in relieved and math.isfinite(float(x["leave_s"]))]
        return t_from, max(t_from + laps * lap, float(relief["watch_end_s"]), max(leaves, default=0.0) + 2 * lap)
    return t_from, t_from + laps * lap


def run_dryrun(scenario_path: str | Path, out_dir: str | Path, options: DryRunOptions = DryRunOptions(),
               *, log=print, status: TextIO | None = None) -> dict:
    """Run the whole dry run; write `out_dir` atomically; return the report dict.

    `scenario_path` is a scenario TOML (planned and exported here), or a plan directory written
    by `convoy-mav plan --out` (flown as it is: e.g. a recorded SITL flight's missions).
    `out_dir` gets: plan/ (what `plan --out` writes), telemetry.tlog, report.json, report.md,
    coverage.png. An existing `out_dir` is replaced only when the run completes; a run that
    completes with a failing verdict is still written (it is a result), and report["passed"]
    says so. `status` gets start_fleet's live status lines (None: discarded).
    """
    # imports here keep `import convoy_mav.dryrun` light and the layering visible
    from convoy_mav.export import read_plan_dir, write_plan_dir
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import load_scenario

    options.check()
    src = Path(scenario_path)
    replan = None
    if src.is_dir():
        read_plan_dir(src)               # a plan directory: refuse a broken one before anything starts
        def write_plan(plan_dir: Path) -> None:
            shutil.copytree(src, plan_dir, ignore=shutil.ignore_patterns("backups"))
    else:
        scenario = load_scenario(src)
        if options.watch_s is not None:
            # the watch rehearsed: the scenario's, this long (its batteries say who relieves whom)
            if not getattr(scenario.aircraft, "endurance_s", None):
                raise PlanError("--watch-s: the scenario gives no [aircraft] endurance_s; expected one battery's "
                                "take-off to landing in seconds, to plan the reliefs of a watch")
            scenario = dataclasses.replace(scenario, plan=dataclasses.replace(scenario.plan, watch_s=options.watch_s))
        plan = make_plan(scenario)
        if options.start == "common" and plan.launch_interval_s > 0 and len(plan.aircraft) > 1:
            raise PlanError(f"--start common starts every aircraft at T0; the scenario launches one every "
                            f"{plan.launch_interval_s:g} s ([launch] interval_s): use the scheduled start")
        def write_plan(plan_dir: Path) -> None:
            write_plan_dir(plan, plan_dir, timing=options.timing)

        def replan(plan_dir: Path, facts: dict, stands: dict | None = None) -> None:
            """Plan again with what the vehicles say (parameters, field elevation; with stands,
            where they stand and the heading they face: link.survey)."""
            sc = scenario
            if stands:
                from convoy_mav.export import LAUNCH_HEADING_TOLERANCE_DEG, LAUNCH_POSITION_TOLERANCE_M
                from convoy_mav.link.survey import launch_from_stands, scenario_with_launch

                sc = scenario_with_launch(sc, *launch_from_stands(
                    stands, position_tolerance_m=LAUNCH_POSITION_TOLERANCE_M,
                    heading_tolerance_deg=LAUNCH_HEADING_TOLERANCE_DEG))
            shutil.rmtree(plan_dir)
            write_plan_dir(make_plan(scenario_with_vehicle_facts(sc, facts)), plan_dir,
                           timing=options.timing)
    result: dict = {}

    def build(tmp: Path) -> None:
        plan_dir = tmp / PLAN_SUBDIR
        write_plan(plan_dir)
        plan_doc, _missions = read_plan_dir(plan_dir)
        result.update(_fly(tmp, plan_dir, plan_doc, options, log=log, status=status, replan=replan))

    try:
        atomic_replace_dir(out_dir, build)
    except OSError as exc:
        raise PlanError(f"--out {out_dir}: cannot write: {exc}") from None
    return result


def _fleet_shape(plan_doc: dict) -> tuple[str, list[int]]:
    """(autopilot, sysids) of the plan's aircraft, as one fake fleet can fly them."""
    acs = plan_doc.get("aircraft") or []
    autopilots = {a.get("autopilot") for a in acs}
    if len(autopilots) != 1:
        raise PlanError(f"aircraft.autopilot: mixed {sorted(map(str, autopilots))}; the dry run flies one personality")
    sysids = [int(a["sysid"]) for a in acs]
    if sysids != list(range(sysids[0], sysids[0] + len(sysids))):
        raise PlanError(f"aircraft.sysids: {sysids}; the dry run needs consecutive system ids")
    return next(iter(autopilots)), sysids


def scenario_with_vehicle_facts(scenario, facts: dict):
    """The scenario with the loiter-deciding values the vehicles reported (link.vehicle_params):
    NAVL1_LIM_BANK, NAVL1_PERIOD, ROLL_LIMIT_DEG, RLL2SRV_TCONST, SITL pitot and earth, home altitude. The
    vehicles must agree."""
    import dataclasses

    vals = [f for f in facts.values() if f.autopilot == "ardupilot"]
    if not vals:
        return scenario
    for key in ("navl1_lim_bank_deg", "navl1_period_s", "sitl_pitot", "sitl_earth", "roll_limit_deg", "roll_tau_s"):
        seen = {getattr(f, key) for f in vals}
        if len(seen) > 1:
            raise PlanError(f"vehicles disagree on {key}: {sorted(map(str, seen))}; one plan needs one value "
                            "(set the parameter alike on every aircraft)")
    f0 = vals[0]
    au = dataclasses.replace(scenario.autopilot, navl1_lim_bank_deg=f0.navl1_lim_bank_deg,
                             navl1_period_s=f0.navl1_period_s, sitl_pitot=f0.sitl_pitot,
                             sitl_earth=f0.sitl_earth)
    # firmware without them (None) leaves the scenario's values
    if f0.roll_limit_deg is not None:
        au = dataclasses.replace(au, roll_limit_deg=f0.roll_limit_deg)
    if f0.roll_tau_s is not None:
        au = dataclasses.replace(au, roll_time_constant_s=f0.roll_tau_s)
    sc = dataclasses.replace(scenario, autopilot=au)
    homes = [f.home_alt_amsl_m for f in vals if f.home_alt_amsl_m is not None]
    if homes and abs(sum(homes) / len(homes) - scenario.launch.alt_amsl_m) > 10.0:
        home = sum(homes) / len(homes)
        sc = dataclasses.replace(sc, launch=dataclasses.replace(sc.launch, alt_amsl_m=home))
        if scenario.convoy.ground_from != GROUND_GIVEN:
            # the convoy's ground was not given: it is the launch ground, which the vehicles say
            sc = dataclasses.replace(sc, convoy=dataclasses.replace(sc.convoy, ground_alt_m=home,
                                                                   ground_from=GROUND_VEHICLES))
    return sc


def _fly(tmp: Path, plan_dir: Path, plan_doc: dict, options: DryRunOptions, *, log, status,
         replan=None) -> dict:
    """Upload, start, fly and measure the plan in `plan_dir`; write the report into `tmp`."""
    from convoy_mav.sim.fleet import Fleet

    autopilot, sysids = _fleet_shape(plan_doc)
    window = _window(plan_doc, options.laps, options.settle_laps, options.late_s, options.lose_s,
                     1.0 if options.connect else options.speedup)
    where = f"{len(options.connect)} vehicle connection(s)" if options.connect else \
        f"a fake fleet at {options.speedup:g}x"
    log(f"dry run: {len(sysids)} x {autopilot}, R {plan_doc['turn_radius_m']:.1f} m, "
        f"r {plan_doc['sensor_radius_m']:.1f} m, lap {plan_doc['lap_s']:.1f} s; flying to t = {window[1]:.0f} s "
        f"on {where}, {options.start} start")
    note = ground_note(plan_doc.get("convoy_ground_from", GROUND_GIVEN))
    if note:
        log(f"convoy ground {float(plan_doc['convoy_alt_amsl_m']):.1f} m AMSL ({note})")
    names = [a["name"] for a in plan_doc["aircraft"]]
    bad = [n for n in options.lose_s if n not in names]
    if bad:        # fake fleet or vehicles of the user's: the report judges those left by name
        raise PlanError(f"--lose {bad[0]}: not an aircraft of the plan (aircraft: {', '.join(names)})")
    if options.connect:
        return _fly_on(tmp, plan_dir, plan_doc, list(options.connect), window, options, "connected",
                       log=log, status=status, replan=replan)
    wind = plan_doc.get("wind") or {}
    acs = plan_doc["aircraft"]
    with Fleet(count=len(sysids), autopilot=autopilot, sysid_base=sysids[0],
               home=(plan_doc["launch_lat_deg"], plan_doc["launch_lon_deg"], plan_doc["launch_alt_amsl_m"]),
               speedup=options.speedup,
               wind=(float(wind.get("speed_mps") or 0.0), float(wind.get("from_deg") or 0.0)),
               loss=options.loss, duplicate=options.duplicate, reorder=options.reorder,
               airspeed_mps=float(acs[0]["airspeed_mps"]), seed=options.seed,
               params=dict(options.sim_params) or None,
               # lined up for take-off as the plan says, as the ground crew would
               headings_deg=[float(a.get("takeoff_heading_deg") or 0.0) for a in acs]) as fleet:
        stop = threading.Event()
        taker = _take_out(fleet, [a["name"] for a in acs], options.lose_s, stop, log) if options.lose_s else None
        try:
            return _fly_on(tmp, plan_dir, plan_doc, fleet.endpoints, window, options, "fake", log=log,
                           status=status, replan=replan)
        finally:
            stop.set()
            if taker is not None:
                taker.join(5.0)


def _take_out(fleet, names: list[str], lose_s: dict[str, float], stop: threading.Event, log) -> threading.Thread:
    """--lose: each named fake vehicle goes silent for good (no datagram either way) that many of
    its own seconds after T0, the first take-off of the fleet (the first vehicle armed)."""
    todo = {names.index(n): t for n, t in lose_s.items()}

    def run() -> None:
        t0 = None
        while todo and not stop.wait(0.01):
            now = [fleet.vehicles[i].call(lambda v: (v.uptime_s, v.aircraft.armed)) for i in range(len(names))]
            if t0 is None:
                if not any(arm for _up, arm in now):
                    continue
                t0 = [up for up, _arm in now]      # each on its own clock
            for i, at in list(todo.items()):
                if now[i][0] - t0[i] >= at:
                    fleet.vehicles[i].drop_link(1e9)
                    del todo[i]
                    log(f"{names[i]}: taken out at +{at:.0f} s (silent for good, --lose)")
    th = threading.Thread(target=run, daemon=True, name="lose")
    th.start()
    return th


def _fly_on(tmp: Path, plan_dir: Path, plan_doc: dict, endpoints: list[str], window, options: DryRunOptions,
            vehicles: str, *, log, status, replan=None) -> dict:
    from convoy_mav.dryrun.recorder import TelemetryRecorder
    from convoy_mav.dryrun.report import analyse, flown_lap_s, write_report
    from convoy_mav.formats.tlog import read_tlog
    from convoy_mav.control.fleet import start_fleet
    from convoy_mav.link.upload import upload_fleet

    t_from, t_to = window
    flown = {"vehicles": vehicles, "connections": endpoints, "start": options.start,
             "keep_phase": options.keep_phase_effective}
    # ready to arm, and what decides the circle they will fly (loiter parameters, field
    # elevation), in one session with the vehicles
    from convoy_mav.export import read_plan_dir
    from convoy_mav.link.vehicle_params import mismatches

    from convoy_mav.link.launch_check import stand_problems

    ready, facts, stands = _meet_vehicles(endpoints, plan_doc, options, log)
    if options.connect:
        flown["ready"] = ready
    flown["vehicle_params"] = {n: f.as_dict() for n, f in facts.items()}
    from convoy_mav.link.errors import PrecheckError
    from convoy_mav.link.vehicle_params import arming_problems

    blocked = [f"{n} (sysid {f.sysid}): {m}" for n, f in facts.items() for m in arming_problems(plan_doc, f)]
    if blocked:        # no new plan mends these: the vehicles would refuse to arm
        raise PrecheckError("the vehicles would refuse to arm the plan's missions; nothing was sent", reasons=blocked)
    differ = sorted({m for f in facts.values() for m in mismatches(plan_doc, f)
                     if m not in arming_problems(plan_doc, f)})
    # where the vehicles stand and the heading they face, against the plan's crew brief
    stood = [p for n, st in stands.items()
             for p in stand_problems(plan_doc, n, st.sysid, home=(st.lat_deg, st.lon_deg), heading_deg=st.heading_deg)]
    differ += stood
    if differ:
        if replan is None:
            log("vehicles differ from the plan directory's assumptions (flown as it is):")
            for d in differ:
                log(f"  {d}")
        else:
            log("planned again with what the vehicles say:")
            for d in differ:
                log(f"  {d}")
            replan(plan_dir, facts, stands if stood else None)
            plan_doc, _m = read_plan_dir(plan_dir)
            window = _window(plan_doc, options.laps, options.settle_laps, options.late_s, options.lose_s,
                     1.0 if options.connect else options.speedup)
            t_from, t_to = window
            if plan_doc.get("convoy_ground_from") == GROUND_VEHICLES:
                log(f"  convoy ground {float(plan_doc['convoy_alt_amsl_m']):.1f} m AMSL "
                    f"({ground_note(GROUND_VEHICLES)})")
        flown["plan_vs_vehicles"] = differ
        flown["replanned"] = replan is not None
    # the vehicles' loiter facts were read above (and planned for, or said); not again
    # a degraded link needs longer to hear every vehicle again after the previous session closed
    # (a fake vehicle answers the last ground socket it heard until the new one gets through)
    hear_s = 15.0 if (options.loss or options.duplicate or options.reorder) else 5.0
    up = upload_fleet(plan_dir, endpoints, backend=options.backend, progress=False, out=io.StringIO(),
                      check_params=False, discover_timeout_s=hear_s)
    log(up.table())
    if not up.ok:
        rep, _ = analyse(plan_doc, upload=up, start=None, tracks={}, window=window, options=options, epoch_s=0.0)
        rep["flown"] = flown
        write_report(tmp, rep, {}, plan_doc)
        return rep
    with TelemetryRecorder(tmp / TLOG_NAME) as rec:
        st = start_fleet(plan_dir, endpoints, duration_s=t_to + 2.0, discover_timeout_s=hear_s,
                         keep_phase=options.keep_phase_effective, delays_s=dict(options.late_s),
                         on_message=rec, out=status if status is not None else io.StringIO(),
                         status_period_s=2.0, start_mode=options.start,
                         arm_timeout_s=60.0 if options.connect else 10.0,
                         position_rate_hz=options.position_hz * (1.0 if options.connect else options.speedup),
                         horizon_s=options.phase_horizon_laps * flown_lap_s(plan_doc))
        gone = sorted(n for _t, n, _why in st.lost) if st is not None else []
        # a vehicle taken out may take its link with it (a SITL killed: its TCP port is gone)
        land_eps = endpoints
        if gone and options.connect and flown.get("ready"):
            land_eps = sorted({r["link"] for n, r in flown["ready"].items() if n not in gone}, key=endpoints.index) \
                if all(r["link"] in endpoints for r in flown["ready"].values()) else endpoints
        # relieved ones start sent home already, and reliefs that never flew, are not landed again
        home = sorted(s.name for s in st.statuses if s.retired_s is not None or (s.relief and not s.started))
        if home:
            # the watch went on until the last swap was done and a lap after (control.fleet): judged through it
            lap = flown_lap_s(plan_doc)
            window = (window[0], max(window[1], max((w.leave_s + lap for w in st.swaps if w.leave_s is not None),
                                                    default=window[1])))
        landing = _land(plan_dir, land_eps, options, rec, status, hear_s, log,
                        names=[a["name"] for a in plan_doc["aircraft"]], skip=gone,
                        home=home) if options.land else None
        epoch_s = rec.epoch_us / 1e6
    tracks = read_tlog(tmp / TLOG_NAME)
    rep, enu = analyse(plan_doc, upload=up, start=st, tracks=tracks, window=window, options=options,
                       epoch_s=epoch_s)
    rep["flown"] = flown
    if landing is not None:
        from convoy_mav.control.land import landing_verdict
        landing_verdict(rep, landing)
    write_report(tmp, rep, enu, plan_doc)
    return rep


def _land(plan_dir: Path, endpoints: list[str], options: DryRunOptions, rec, status, hear_s: float, log,
          names: list[str], skip: list[str] = (), home: list[str] = ()):
    """The end of the watch: `convoy-mav land`'s code, on the same vehicles, in the same tlog
    (the aircraft start found lost are not sent home: nothing is sent to them; nor are those
    `home` already: relieved in flight, or reliefs that never flew)."""
    from convoy_mav.control.land import land_fleet

    names = [n for n in names if n not in skip and n not in home]
    log("landing: one at a time at the crew's interval" + (f" ({', '.join(skip)} lost: not sent home)" if skip else ""))
    if not names:
        return None
    return land_fleet(plan_dir, endpoints, interval_s=options.land_interval_s, on_message=rec,
                      only=names if skip or home else None,
                      discover_timeout_s=hear_s, out=status if status is not None else io.StringIO(),
                      position_rate_hz=options.position_hz * (1.0 if options.connect else options.speedup))


def _meet_vehicles(endpoints: list[str], plan_doc: dict, options: DryRunOptions, log) -> tuple[dict, dict, dict]:
    """One session with the vehicles before upload: wait until each plan aircraft's vehicle is
    heard and ready to arm (fix, home, pre-arm checks; printed per vehicle for vehicles the user
    runs), then read its loiter facts (link.vehicle_params). Returns (what each said it is, facts)."""
    from convoy_mav.link.connection import AUTOPILOT_NAMES, GroundStation
    from convoy_mav.link.ready import wait_ready
    from convoy_mav.link.vehicle_params import loiter_facts

    acs = {a["name"]: (int(a["sysid"]), a.get("autopilot", "ardupilot")) for a in plan_doc["aircraft"]}
    out = _LogWriter(log) if options.connect else None      # a fake fleet is ready at once: quiet
    with GroundStation(endpoints) as gs:
        found = gs.require([s for s, _ in acs.values()], timeout_s=min(30.0, options.ready_timeout_s))
        for name, (sid, _ap) in acs.items():   # the streams readiness needs, at the vehicles' defaults or better
            link, info = found[sid]
            for msg_id in (1, 24):         # SYS_STATUS, GPS_RAW_INT at 1 Hz
                link.send(lambda mav, sid=sid, c=info.compid, m=msg_id: mav.command_long_send(
                    sid, c, 511, 0, m, 1e6, 0, 0, 0, 0, 0))
        wait_ready({n: (found[s][0], s, found[s][1].compid) for n, (s, _ap) in acs.items()},
                   timeout_s=options.ready_timeout_s, out=out)
        ready = {n: {"sysid": s, "autopilot": AUTOPILOT_NAMES.get(found[s][1].autopilot, str(found[s][1].autopilot)),
                     "mav_type": found[s][1].mav_type, "link": found[s][0].endpoint.url}
                 for n, (s, _ap) in acs.items()}
        facts = {n: loiter_facts(n, found[s][0], s, found[s][1].compid, ap) for n, (s, ap) in acs.items()}
        from convoy_mav.link.launch_check import read_stands
        from convoy_mav.link.survey import Stand

        seen = read_stands({n: (found[s][0], s, found[s][1].compid) for n, (s, _ap) in acs.items()})
        stands = {}
        for n, (s, _ap) in acs.items():
            home = found[s][0].latest(s, "HOME_POSITION")
            if home is not None:
                stands[n] = Stand(n, s, home.latitude / 1e7, home.longitude / 1e7, home.altitude / 1000.0,
                                  seen[n][1])
    return ready, facts, stands


class _LogWriter:
    """A file-like `out` for status lines that sends each line to `log`."""

    def __init__(self, log):
        self.log = log

    def write(self, text: str) -> int:
        for line in text.splitlines():
            if line.strip():
                self.log(line)
        return len(text)

    def flush(self) -> None:
        pass
