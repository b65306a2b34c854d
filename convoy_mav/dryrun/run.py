"""The dry run: plan -> export -> upload -> start -> fly -> measure, on fake vehicles.

It uses the same code a user runs against real aircraft: `export.write_plan_dir`, then
`link.upload.upload_fleet` and `link.start.start_fleet` over real MAVLink UDP sockets on
127.0.0.1 to a `sim.fleet.Fleet` of fake ArduPilot/PX4 vehicles. The fake vehicles share no
objects with the ground side. Coverage is measured from the telemetry the ground station
received (recorded as a .tlog in vehicle time), not from the simulator's state.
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
        wind = plan_doc.get("wind") or {}
        log(f"dry run: {plan.n_aircraft} x {next(iter(autopilots))}, R {plan.turn_radius_m:.1f} m, "
            f"r {plan.sensor_radius_m:.1f} m, lap {plan.lap_s:.1f} s; flying to t = {t_to:.0f} s "
            f"at {options.speedup:g}x")
        upload_text = io.StringIO()
        with Fleet(count=plan.n_aircraft, autopilot=next(iter(autopilots)), sysid_base=sysids[0],
                   home=(plan.launch_lat_deg, plan.launch_lon_deg, plan.launch_alt_amsl_m),
                   speedup=options.speedup,
                   wind=(float(wind.get("speed_mps") or 0.0), float(wind.get("from_deg") or 0.0)),
                   loss=options.loss, duplicate=options.duplicate, reorder=options.reorder,
                   airspeed_mps=plan.aircraft[0].airspeed_mps, seed=options.seed,
                   # lined up for take-off as the plan says, as the ground crew would
                   headings_deg=[float(a.get("takeoff_heading_deg") or 0.0) for a in plan_doc["aircraft"]]
                   ) as fleet:
            up = upload_fleet(plan_dir, fleet.endpoints, backend=options.backend, progress=False,
                              out=upload_text)
            log(up.table())
            if not up.ok:
                rep, _ = analyse(plan_doc, upload=up, start=None, tracks={}, window=(t_from, t_to),
                                 options=options, epoch_s=0.0)
                result.update(rep)
                write_report(tmp, result, {}, plan_doc)
                return
            with TelemetryRecorder(tmp / TLOG_NAME) as rec:
                st = start_fleet(plan_dir, fleet.endpoints, duration_s=t_to + 2.0,
                                 keep_phase=options.keep_phase, delays_s=dict(options.late_s),
                                 on_message=rec, out=status if status is not None else io.StringIO(),
                                 status_period_s=2.0,
                                 position_rate_hz=options.position_hz * options.speedup,
                                 horizon_s=options.phase_horizon_laps * flown_lap_s(plan_doc))
                epoch_s = rec.epoch_us / 1e6
        from convoy_mav.formats.tlog import read_tlog
        tracks = read_tlog(tmp / TLOG_NAME)
        rep, enu = analyse(plan_doc, upload=up, start=st, tracks=tracks, window=(t_from, t_to),
                           options=options, epoch_s=epoch_s)
        result.update(rep)
        write_report(tmp, result, enu, plan_doc)

    try:
        atomic_replace_dir(out_dir, build)
    except OSError as exc:
        raise PlanError(f"--out {out_dir}: cannot write: {exc}") from None
    return result
