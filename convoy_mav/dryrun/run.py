"""The dry run: plan -> export -> upload -> start -> fly -> measure, on simulated vehicles.

It uses the same code a user runs against real aircraft: `export.write_plan_dir`, then
`link.upload.upload_fleet` and `link.start.start_fleet` over real MAVLink sockets. The vehicles
are either a `sim.fleet.Fleet` of fake ArduPilot/PX4 vehicles it starts on 127.0.0.1 (sharing no
objects with the ground side), or vehicles the user already runs (`connect`: ArduPilot's or
PX4's SITL, hardware in the loop), which it never starts or configures: it waits until they are
ready to arm (GPS fix, home, pre-arm checks), arms them normally, and flies them. Coverage is
measured from the telemetry the ground station received (recorded as a .tlog in vehicle time),
not from any simulator's state.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from convoy_mav.errors import PlanError
from convoy_mav.fileio import atomic_replace_dir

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
    connect: tuple[str, ...] = ()    # vehicles the user runs (connection strings); () = fake fleet
    start: str = "scheduled"         # "scheduled" (this tool's start) | "common" (all to AUTO at once)
    ready_timeout_s: float = 300.0   # wall seconds to wait for --connect vehicles to be ready to arm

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
        if self.connect and (self.loss or self.duplicate or self.reorder):
            raise PlanError("--loss/--duplicate/--reorder: degrade the simulated links of the fake fleet; "
                            "not available with --connect")

    @property
    def keep_phase_effective(self) -> bool:
        """Phase keeping is this tool's in-flight correction: never part of a common start."""
        return self.keep_phase and self.start == "scheduled"


def _window(plan_doc: dict, laps: float, settle_laps: float) -> tuple[float, float]:
    """Steady coverage window in plan time (s after T0): `settle_laps` laps after every aircraft
    has made its first planned entry, for `laps` laps (laps the aircraft really fly)."""
    firsts = [r["first_entry_s"] for r in plan_doc.get("schedule", []) if r.get("first_entry_s") is not None]
    if not firsts:
        raise PlanError("plan.json: no first_entry_s in the schedule; cannot place the coverage window")
    from convoy_mav.dryrun.report import flown_lap_s

    lap = flown_lap_s(plan_doc)
    t_from = max(firsts) + settle_laps * lap
    return t_from, t_from + laps * lap


def run_dryrun(scenario_path: str | Path, out_dir: str | Path, options: DryRunOptions = DryRunOptions(),
               *, log=print, status: TextIO | None = None) -> dict:
    """Run the whole dry run; write `out_dir` atomically; return the report dict.

    `out_dir` gets: plan/ (what `plan --out` writes), telemetry.tlog, report.json, report.md,
    coverage.png. An existing `out_dir` is replaced only when the run completes; a run that
    completes with a failing verdict is still written (it is a result), and report["passed"]
    says so. `status` gets start_fleet's live status lines (None: discarded).
    """
    # imports here keep `import convoy_mav.dryrun` light and the layering visible
    from convoy_mav.dryrun.recorder import TelemetryRecorder
    from convoy_mav.dryrun.report import analyse, flown_lap_s, write_report
    from convoy_mav.export import read_plan_dir, write_plan_dir
    from convoy_mav.link.start import start_fleet
    from convoy_mav.link.upload import upload_fleet
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import load_scenario
    from convoy_mav.sim.fleet import Fleet

    options.check()
    scenario = load_scenario(scenario_path)
    plan = make_plan(scenario)
    autopilots = {a.autopilot for a in plan.aircraft}
    if len(autopilots) != 1:
        raise PlanError(f"aircraft.autopilot: mixed {sorted(autopilots)}; the dry run flies one personality")
    sysids = [a.sysid for a in plan.aircraft]
    if sysids != list(range(sysids[0], sysids[0] + len(sysids))):
        raise PlanError(f"aircraft.sysids: {sysids}; the dry run needs consecutive system ids")
    result: dict = {}

    def build(tmp: Path) -> None:
        plan_dir = tmp / PLAN_SUBDIR
        write_plan_dir(plan, plan_dir, timing=options.timing)
        plan_doc, _missions = read_plan_dir(plan_dir)
        t_from, t_to = _window(plan_doc, options.laps, options.settle_laps)
        where = f"{len(options.connect)} vehicle connection(s)" if options.connect else \
            f"a fake fleet at {options.speedup:g}x"
        log(f"dry run: {plan.n_aircraft} x {next(iter(autopilots))}, R {plan.turn_radius_m:.1f} m, "
            f"r {plan.sensor_radius_m:.1f} m, lap {plan.lap_s:.1f} s; flying to t = {t_to:.0f} s "
            f"on {where}, {options.start} start")
        if options.connect:
            fly(tmp, plan_dir, plan_doc, list(options.connect), (t_from, t_to), vehicles="connected")
            return
        wind = plan_doc.get("wind") or {}
        with Fleet(count=plan.n_aircraft, autopilot=next(iter(autopilots)), sysid_base=sysids[0],
                   home=(plan.launch_lat_deg, plan.launch_lon_deg, plan.launch_alt_amsl_m),
                   speedup=options.speedup,
                   wind=(float(wind.get("speed_mps") or 0.0), float(wind.get("from_deg") or 0.0)),
                   loss=options.loss, duplicate=options.duplicate, reorder=options.reorder,
                   airspeed_mps=plan.aircraft[0].airspeed_mps, seed=options.seed,
                   # lined up for take-off as the plan says, as the ground crew would
                   headings_deg=[float(a.get("takeoff_heading_deg") or 0.0) for a in plan_doc["aircraft"]]
                   ) as fleet:
            fly(tmp, plan_dir, plan_doc, fleet.endpoints, (t_from, t_to), vehicles="fake")

    def fly(tmp: Path, plan_dir: Path, plan_doc: dict, endpoints: list[str], window, *, vehicles: str) -> None:
        t_from, t_to = window
        flown = {"vehicles": vehicles, "connections": endpoints, "start": options.start,
                 "keep_phase": options.keep_phase_effective}
        if options.connect:
            flown["ready"] = _wait_connected_ready(endpoints, plan, options, log)
        up = upload_fleet(plan_dir, endpoints, backend=options.backend, progress=False, out=io.StringIO())
        log(up.table())
        if not up.ok:
            rep, _ = analyse(plan_doc, upload=up, start=None, tracks={}, window=window, options=options,
                             epoch_s=0.0)
            result.update(rep, flown=flown)
            write_report(tmp, result, {}, plan_doc)
            return
        with TelemetryRecorder(tmp / TLOG_NAME) as rec:
            st = start_fleet(plan_dir, endpoints, duration_s=t_to + 2.0,
                             keep_phase=options.keep_phase_effective, delays_s=dict(options.late_s),
                             on_message=rec, out=status if status is not None else io.StringIO(),
                             status_period_s=2.0, start_mode=options.start,
                             arm_timeout_s=60.0 if options.connect else 10.0,
                             position_rate_hz=options.position_hz * (1.0 if options.connect else options.speedup),
                             horizon_s=options.phase_horizon_laps * flown_lap_s(plan_doc))
            epoch_s = rec.epoch_us / 1e6
        from convoy_mav.formats.tlog import read_tlog
        tracks = read_tlog(tmp / TLOG_NAME)
        rep, enu = analyse(plan_doc, upload=up, start=st, tracks=tracks, window=window,
                           options=options, epoch_s=epoch_s)
        result.update(rep, flown=flown)
        write_report(tmp, result, enu, plan_doc)

    try:
        atomic_replace_dir(out_dir, build)
    except OSError as exc:
        raise PlanError(f"--out {out_dir}: cannot write: {exc}") from None
    return result


def _wait_connected_ready(endpoints: list[str], plan, options: DryRunOptions, log) -> dict:
    """Vehicles the user runs: wait until each plan aircraft's vehicle is heard and ready to arm
    (fix, home, pre-arm checks), printing what each waits for. Returns what each said it is."""
    from convoy_mav.link.connection import AUTOPILOT_NAMES, GroundStation
    from convoy_mav.link.ready import wait_ready

    sysids = {a.name: a.sysid for a in plan.aircraft}
    out = _LogWriter(log)
    with GroundStation(endpoints) as gs:
        found = gs.require(sysids.values(), timeout_s=min(30.0, options.ready_timeout_s))
        for name, sid in sysids.items():   # the streams readiness needs, at the vehicles' defaults or better
            link, info = found[sid]
            for msg_id in (1, 24):         # SYS_STATUS, GPS_RAW_INT at 1 Hz
                link.send(lambda mav, sid=sid, c=info.compid, m=msg_id: mav.command_long_send(
                    sid, c, 511, 0, m, 1e6, 0, 0, 0, 0, 0))
        wait_ready({n: (found[s][0], s, found[s][1].compid) for n, s in sysids.items()},
                   timeout_s=options.ready_timeout_s, out=out)
        return {n: {"sysid": s, "autopilot": AUTOPILOT_NAMES.get(found[s][1].autopilot, str(found[s][1].autopilot)),
                    "mav_type": found[s][1].mav_type, "link": found[s][0].endpoint.url}
                for n, s in sysids.items()}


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
