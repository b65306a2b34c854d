"""`convoy-mav dryrun SCENARIO`: prove a plan on fake vehicles over real MAVLink before flight."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from convoy_mav.errors import PlanError

NAME = "dryrun"
ORDER = 10
HELP = "plan, upload to simulated aircraft over MAVLink, fly, and measure convoy coverage"
DESCRIPTION = (
    "Plan the scenario, export the missions, start a fleet of fake ArduPilot/PX4 vehicles on "
    "127.0.0.1 (or, with --connect, use vehicles you run: ArduPilot or PX4 SITL, hardware in the "
    "loop), upload and verify every mission over MAVLink with the same code as `upload`, start "
    "them with the same code as `start`, record the telemetry, and measure coverage of the convoy "
    "against the plan. Writes OUT/plan/, OUT/telemetry.tlog, OUT/report.json, OUT/report.md and "
    "OUT/coverage.png. Exit code 0: the plan held; 1: it did not (report says why); 2: bad input."
)


def _late(text: str) -> tuple[str, float]:
    name, sep, sec = text.partition("=")
    try:
        if not sep:
            raise ValueError
        return name, float(sec)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--late {text!r}: expected NAME=SECONDS, e.g. uav2=10") from None


def _lose(text: str) -> tuple[str, float]:
    name, sep, sec = text.partition("=")
    try:
        if not sep or not name:
            raise ValueError
        t = float(sec)
        if not (t > 0 and t < 1e6):
            raise ValueError
        return name, t
    except ValueError:
        raise argparse.ArgumentTypeError(f"--lose {text!r}: expected NAME=SECONDS after T0 (> 0), "
                                         f"e.g. uav3=400") from None


def _sim_param(text: str) -> tuple[str, float]:
    name, sep, val = text.partition("=")
    try:
        if not sep or not name.strip():
            raise ValueError
        return name.strip(), float(val)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--sim-param {text!r}: expected NAME=NUMBER, e.g. SIM_PITOT_SITL=1") from None


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", metavar="SCENARIO.toml",
                   help="scenario file (see missions/), or a plan directory written by `plan --out` to fly as it is")
    p.add_argument("--out", metavar="DIR", help="output directory (default: out/<scenario name>); "
                   "replaced only when the run completes")
    p.add_argument("--speedup", type=float, default=25.0,
                   help="simulated seconds per wall-clock second (default 25)")
    p.add_argument("--laps", type=float, default=4.0,
                   help="length of the coverage window, in laps of the circle (default 4)")
    p.add_argument("--settle-laps", type=float, default=1.0,
                   help="laps after the last aircraft's first entry before the window opens (default 1); "
                   "when continuous coverage really began is reported either way")
    p.add_argument("--loss", type=float, default=0.0, help="packet loss probability on every link (0..1)")
    p.add_argument("--duplicate", type=float, default=0.0, help="packet duplication probability (0..1)")
    p.add_argument("--reorder", type=float, default=0.0, help="packet reordering probability (0..1)")
    p.add_argument("--backend", choices=("pymavlink", "mavsdk"), default="pymavlink",
                   help="upload backend (default pymavlink)")
    p.add_argument("--timing", choices=("mission", "release"), default=None,
                   help="timing offsets in the missions, or ground release from staging holds (default: "
                   "release when the scenario launches one at a time, [launch] interval_s; else mission)")
    p.add_argument("--no-keep-phase", action="store_true", help="do not correct phase drift with airspeed")
    p.add_argument("--late", type=_late, action="append", default=[], metavar="NAME=SECONDS",
                   help="start this aircraft late (rehearse a late start); repeatable")
    p.add_argument("--lose", type=_lose, action="append", default=[], metavar="NAME=SECONDS",
                   help="rehearse a loss: this aircraft is taken out SECONDS after T0 (the fake fleet's goes "
                   "silent for good; with --connect you take it out yourself, e.g. stop its SITL); start finds "
                   "it lost and re-spaces the others, judged against the paper's bound for those left; repeatable")
    p.add_argument("--connect", action="append", default=[], metavar="URL",
                   help="fly vehicles you run instead of fake ones (repeat per vehicle or link; e.g. "
                   "tcp:127.0.0.1:5760 for ArduPilot SITL, udpin:127.0.0.1:14550 for PX4 SITL); they are "
                   "waited for until ready to arm, then armed normally, never force-armed")
    p.add_argument("--start", choices=("scheduled", "common"), default="scheduled",
                   help="scheduled (default): this tool's start, each aircraft at its offset, phase kept "
                   "in flight; common: arm all, switch all to AUTO at one instant, no correction after")
    p.add_argument("--ready-timeout", type=float, default=300.0, metavar="SECONDS",
                   help="with --connect: how long to wait for the vehicles to be ready to arm (default 300)")
    p.add_argument("--sim-param", type=_sim_param, action="append", default=[], metavar="NAME=VALUE",
                   help="fake vehicles: a parameter at boot, repeatable (e.g. SIM_PITOT_SITL=1 flies ArduPilot "
                   "SITL's airspeed artifact, to compare with SITL logs)")
    p.add_argument("--watch-s", type=float, default=None, metavar="SECONDS",
                   help="rehearse a watch this long instead of the scenario's [plan] watch_s (needs "
                   "[aircraft] endurance_s): the reliefs it takes are planned and flown")
    p.add_argument("--no-land", action="store_true",
                   help="skip the landing after the watch (default: land every aircraft, one at a time, as "
                   "`convoy-mav land` does, and report it)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the simulated link faults and gusts")
    p.add_argument("--json", action="store_true", help="print the report as JSON instead of the summary")


def _default_timing(scenario: Path, start: str) -> str:
    """As `plan`: ground release for a crew launching one at a time, else the missions' own."""
    if start == "common" or scenario.is_dir() or not scenario.is_file():
        return "mission"
    from convoy_mav.scenario import load_scenario

    return "release" if load_scenario(scenario).launch.interval_s > 0 else "mission"


def run(args: argparse.Namespace) -> int:
    from convoy_mav.dryrun.report import report_markdown
    from convoy_mav.dryrun.run import DryRunOptions, run_dryrun

    scenario = Path(args.scenario)
    out = Path(args.out) if args.out else Path("out") / scenario.stem
    if out.exists() and not out.is_dir():
        raise PlanError(f"--out {out}: exists and is not a directory")
    if args.timing is None:
        args.timing = _default_timing(scenario, args.start)
    opts = DryRunOptions(speedup=args.speedup, laps=args.laps, settle_laps=args.settle_laps, loss=args.loss, duplicate=args.duplicate,
                         reorder=args.reorder, backend=args.backend, keep_phase=not args.no_keep_phase,
                         timing=args.timing, seed=args.seed, late_s=dict(args.late), lose_s=dict(args.lose),
                         connect=tuple(args.connect), start=args.start, ready_timeout_s=args.ready_timeout,
                         sim_params=dict(args.sim_param), land=not args.no_land, watch_s=args.watch_s)
    quiet = args.json
    rep = run_dryrun(scenario, out, opts, log=(lambda *a, **k: None) if quiet else print,
                     status=None if quiet else sys.stdout)
    if args.json:
        print(json.dumps(rep, indent=2, default=str))
    else:
        print(report_markdown(rep))
        print(f"wrote {out}/ (report.md, report.json, coverage.png, telemetry.tlog, plan/)")
    return 0 if rep.get("passed") else 1
