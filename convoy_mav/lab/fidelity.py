"""`python -m convoy_mav.lab.fidelity`: the fidelity benchmark, real ArduPlane SITL beside the fake vehicles.

For every cell of the matrix (lab.scenarios.MATRIX: field at sea level, 1,000 m and 2,500 m;
timing slack about 2 % and 15 %; calm and 6 m/s wind, SIM_WIND_SPD/SIM_WIND_DIR on the SITL),
flies the cell's scenario through `dryrun --connect` on ArduPlane SITL twice (`--start common`:
the missions' own timing; `--start scheduled`: this tool's start and phase keeping) and through the
fake-vehicle dry run (with the SITL's own artifact and parameters, lab.arduplane.SITL_LIKE_PARAMS, so
that like is compared with like), and prints coverage, longest gap, flown radius and the worst entry error
relative to the fleet side by side. Printed figures, not a test; needs ARDUPLANE (lab.arduplane).
`--fake-only` runs just the fake column (no SITL needed).

`--random K --seed S` flies the first K cells of the randomized matrix instead
(lab.scenarios.random_cells: convoy bearing and distance, runway heading, cw/ccw, N or N + 1,
launch interval, one aircraft late, wind, field elevation; the seed is printed, and drawn and
printed when not given): "real scheduled" on SITL and "fake scheduled" on the fake vehicles, each
launched one at a time as the crew brief says (ground release from the holds, the late aircraft
started late) and landed after the watch. Per run: coverage once the fleet has joined (the
report's window), longest gap, the closest approach between airborne aircraft (report.json
`separation`, and the landing's), whether every aircraft landed, the worst entry error.
`--list` prints the cells without flying.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import shutil
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

RUNS = ("real common", "real scheduled", "fake common", "fake scheduled")
RANDOM_RUNS = ("real scheduled", "fake scheduled")


def summarise(rep: dict) -> dict:
    """The figures of one dry run report that the table shows."""
    cov = rep.get("coverage") or {}
    radii = [a["flown"]["mean_radius_m"] for a in rep.get("aircraft", []) if a.get("flown")]
    rel = [abs(a["relative_slot_error_s"]) for a in rep.get("aircraft", []) if a.get("relative_slot_error_s") is not None]
    win = rep.get("window_s") or [None, None]
    return {"covered": cov.get("covered_fraction"), "longest_gap_s": cov.get("longest_gap_s"),
            "window_s": list(win), "continuous_from_s": cov.get("continuous_from_s"),
            "flown_radius_m": round(sum(radii) / len(radii), 1) if radii else None,
            "planned_radius_m": rep.get("planned", {}).get("turn_radius_m"),
            "worst_entry_error_s": round(max(rel), 2) if rel else None,
            "common_offset_s": (rep.get("timing") or {}).get("common_slot_offset_s"),
            **separation_figures(rep), **landing_figures(rep),
            "slot_errors_s": {a["aircraft"]: [a.get("slot_error_s"), a.get("relative_slot_error_s")]
                              for a in rep.get("aircraft", []) if a.get("slot_error_s") is not None},
            "passed": bool(rep.get("passed")), "failures": rep.get("failures", [])[:3]}


def _f(v) -> float | None:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def separation_figures(rep: dict) -> dict:
    """The closest approach between airborne aircraft from report.json `separation` (read
    defensively: a report from before it, or a partial one, gives None): the least-margin approach
    (horizontal, vertical, 3-D m, pair, phases, time) and per phase the horizontal/vertical m."""
    sep = rep.get("separation")
    out: dict = {"closest_m": None, "closest_h_m": None, "closest_v_m": None, "closest": None,
                 "separated": None, "closest_by_phase": {}}
    if not isinstance(sep, dict):
        return out
    c = sep.get("closest")
    if isinstance(c, dict):
        h, v = _f(c.get("horizontal_m")), _f(c.get("vertical_m"))
        out.update(closest_h_m=h, closest_v_m=v,
                   closest_m=None if h is None else round(math.hypot(h, v or 0.0), 1),
                   closest={k: c.get(k) for k in ("pair", "phases", "t_s")})
    if "separated" in sep:
        out["separated"] = bool(sep.get("separated"))
    for p, a in (sep.get("by_phase") or {}).items():
        if isinstance(a, dict):
            out["closest_by_phase"][p] = [_f(a.get("horizontal_m")), _f(a.get("vertical_m")), a.get("pair")]
    return out


def landing_figures(rep: dict) -> dict:
    """Whether every aircraft landed (report.json `landing`; None: no landing in the report) and
    the landing's closest approach (3-D m)."""
    land = rep.get("landing")
    if not isinstance(land, dict):
        return {"landed": None, "landed_count": None, "landing_closest_m": None}
    acs = [a for a in land.get("aircraft") or [] if isinstance(a, dict)]
    n = sum(1 for a in acs if a.get("landed"))
    all_landed = land.get("all_landed")
    if all_landed is None:
        all_landed = bool(acs) and n == len(acs)
    return {"landed": bool(all_landed), "landed_count": [n, len(acs)],
            "landing_closest_m": _f(land.get("closest_approach_m"))}


def run_cell(cell, runs=RUNS, speedup: float = 10.0, log=print, compensate: bool = True,
             sim_params: dict | None = None, keep_dir: Path | None = None, fake_speedup: float = 25.0) -> dict[str, dict]:
    """Fly the runs of one cell (a fixed-matrix Cell or a RandomCell); with keep_dir, each run's
    dry-run directory (report, telemetry, plan) is kept as keep_dir/<cell>/<run> to take an
    outlier apart afterwards. A random cell is flown as its crew launches it: one at a time at its
    interval (ground release from the holds), its late aircraft late, landed after the watch."""
    from convoy_mav.dryrun.run import DryRunOptions, run_dryrun
    from convoy_mav.lab.arduplane import SITL_LIKE_PARAMS
    from convoy_mav.lab.scenarios import RandomCell, cell_toml, random_cell_toml
    from convoy_mav.lab.sitl_dryrun import fleet_for
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import load_scenario

    out: dict[str, dict] = {}
    quiet = lambda *a, **k: None  # noqa: E731
    crew = isinstance(cell, RandomCell)
    with tempfile.TemporaryDirectory(prefix="convoy-mav-fidelity-") as tmp:
        sc = Path(tmp) / f"{cell.name}.toml"
        sc.write_text(random_cell_toml(cell, compensate=compensate) if crew else cell_toml(cell, compensate=compensate))
        plan = make_plan(load_scenario(sc))
        how = {}
        src: Path = sc
        if crew:    # as `convoy-mav dryrun` flies it: release timing for a one-at-a-time launch, landed
            timing = "release" if plan.launch_interval_s > 0 else "mission"
            how = dict(timing=timing, late_s=dict(cell.late), land=True)
            # the missions built once per cell (tens of seconds to minutes for a one-at-a-time
            # launch) and flown as they are by every run, SITL and fake alike: one plan compared.
            # The cell's [autopilot] keys are the SITL's, so the dry run would not plan again.
            src = _plan_dir_for(cell, plan, timing, Path(tmp), keep_dir, log)
        for run in runs:
            where, start = run.split()
            t = time.monotonic()
            try:
                if where == "real":
                    with fleet_for(plan, speedup=speedup) as fleet:
                        rep = run_dryrun(src, Path(tmp) / run.replace(" ", "-"),
                                         DryRunOptions(connect=tuple(fleet.endpoints), start=start, **how), log=quiet)
                else:       # like with like: the fake flies the SITL's artifact and parameters
                    rep = run_dryrun(src, Path(tmp) / run.replace(" ", "-"),
                                     DryRunOptions(start=start, speedup=fake_speedup,
                                                   sim_params={**SITL_LIKE_PARAMS, **(sim_params or {})}, **how),
                                     log=quiet)
                out[run + ("" if compensate else ", comp off")] = summarise(rep)
            except Exception as exc:      # a benchmark row, not a crash: say what failed
                out[run + ("" if compensate else ", comp off")] = {"error": f"{type(exc).__name__}: {exc}"}
            key = run + ("" if compensate else ", comp off")
            out.setdefault(key, {"error": "not flown"})
            done = Path(tmp) / run.replace(" ", "-")
            if keep_dir is not None and done.is_dir():
                shutil.copytree(done, Path(keep_dir) / cell.name / key.replace(" ", "-").replace(",", ""),
                                dirs_exist_ok=True)
            log(f"{cell.name:28s} {key:25s} {_cell_text(out[key])}  ({time.monotonic() - t:.0f} s)")
    return out


def _plan_dir_for(cell, plan, timing: str, tmp: Path, keep_dir: Path | None, log) -> Path:
    """The cell's plan directory: one kept from an earlier run of the same cell (keep_dir/<cell>/plan,
    or a run's plan/ under keep_dir/<cell>), else written now (and kept there)."""
    from convoy_mav.export import write_plan_dir

    if keep_dir is not None:
        here = Path(keep_dir) / cell.name
        for cand in [here / "plan", *sorted(here.glob("*/plan"))]:
            if (cand / "plan.json").is_file():
                log(f"{cell.name:28s} missions from {cand}")
                return cand
    t = time.monotonic()
    out = tmp / "plan"
    write_plan_dir(plan, out, timing=timing)
    log(f"{cell.name:28s} missions built ({timing} timing) in {time.monotonic() - t:.0f} s")
    if keep_dir is not None:
        shutil.copytree(out, Path(keep_dir) / cell.name / "plan", dirs_exist_ok=True)
    return out


def release_timeline(run_dir: str | Path) -> list[dict]:
    """Per aircraft of one kept dry run (report.json, plan/plan.json, telemetry.tlog), on its own
    clock since its T0: when it was armed (its launch), reached its hold, and was released (the
    release item became current) against the plan's release_s, and joined (the circle item).
    From MISSION_CURRENT and HEARTBEAT in the tlog, timed by the vehicle's time_boot_ms."""
    from pymavlink import mavutil

    run_dir = Path(run_dir)
    rep = json.loads((run_dir / "report.json").read_text())
    plan = json.loads((run_dir / "plan" / "plan.json").read_text())
    t0 = (rep.get("time_base") or {}).get("t0_vehicle_s") or {}
    by_sysid = {int(a["sysid"]): a for a in plan.get("aircraft", [])}
    sched = {r["name"]: r for r in plan.get("schedule", [])}
    crew = {r["name"]: r for r in (plan.get("crew") or {}).get("launch") or []}
    rows = {}
    for sid, a in by_sysid.items():
        items = {r["role"]: int(r["seq"]) for r in (a.get("timeline") or {}).get("items") or []}
        rows[sid] = {"aircraft": a["name"], "planned_launch_s": (crew.get(a["name"]) or {}).get("launch_s"),
                     "armed_s": None, "hold_s": None, "planned_release_s": (sched.get(a["name"]) or {}).get("release_s"),
                     "released_s": None, "planned_join_s": (sched.get(a["name"]) or {}).get("join_s"), "joined_s": None,
                     "_seq": (items.get("staging"), items.get("join"), items.get("circle"))}
    m = mavutil.mavlink_connection(str(run_dir / "telemetry.tlog"), notimestamps=False)
    boot: dict[int, float] = {}
    try:
        while (msg := m.recv_match(type=["GLOBAL_POSITION_INT", "HEARTBEAT", "MISSION_CURRENT"])) is not None:
            sid = msg.get_srcSystem()
            r = rows.get(sid)
            if r is None:
                continue
            if msg.get_type() == "GLOBAL_POSITION_INT":
                boot[sid] = msg.time_boot_ms / 1000.0
                continue
            if sid not in boot or t0.get(r["aircraft"]) is None:
                continue
            t = round(boot[sid] - float(t0[r["aircraft"]]), 1)
            if msg.get_type() == "HEARTBEAT":
                if r["armed_s"] is None and msg.base_mode & 128 and msg.type == 1:
                    r["armed_s"] = t
                continue
            hold, join, circle = r["_seq"]
            if hold is not None and msg.seq == hold and r["hold_s"] is None:
                r["hold_s"] = t
            if join is not None and msg.seq == join and r["released_s"] is None:
                r["released_s"] = t
            if circle is not None and msg.seq == circle and r["joined_s"] is None:
                r["joined_s"] = t
    finally:
        m.close()
    out = []
    for r in rows.values():
        r.pop("_seq")
        if r["released_s"] is not None and r["planned_release_s"] is not None:
            r["release_late_s"] = round(r["released_s"] - float(r["planned_release_s"]), 1)
        out.append(r)
    return out


def _cell_text(s: dict) -> str:
    if "error" in s:
        return "error: " + s["error"][:60]
    if s.get("covered") is None:
        return "no coverage measured"
    e = s["worst_entry_error_s"]
    return (f"{s['covered'] * 100:6.2f} % gap {s['longest_gap_s']:5.1f} s R {s['flown_radius_m']} m "
            f"entry err {'-' if e is None else f'{e:.2f}'} s closest {_closest_text(s)} "
            f"landed {_landed_text(s)}")


def _closest_text(s: dict) -> str:
    """'h/v m' of the least-margin approach between airborne aircraft, '-' if not measured."""
    h, v = s.get("closest_h_m"), s.get("closest_v_m")
    if h is None:
        return "-"
    return f"{h:.0f}/{0.0 if v is None else v:.0f}" + ("" if s.get("separated") is not False else " BELOW")


def _landed_text(s: dict) -> str:
    if s.get("landed") is None:
        return "-"
    n = s.get("landed_count") or [None, None]
    return ("yes" if s["landed"] else "NO") + (f" {n[0]}/{n[1]}" if n[0] is not None else "")


def crew_table(results: dict[str, dict[str, dict]], runs=RANDOM_RUNS) -> str:
    """Markdown table of the randomized matrix: per run coverage % once joined, longest gap s,
    closest approach between airborne aircraft (horizontal/vertical m), every aircraft landed,
    worst entry error s."""
    head = "| cell | " + " | ".join(f"{r}: cover %, gap s, closest h/v m, landed, entry err s" for r in runs) + " |"
    lines = [head, "|" + "---|" * (1 + len(runs))]
    for name, row in results.items():
        cells = []
        for r in runs:
            s = row.get(r)
            if not s:
                cells.append("not run")
            elif "error" in s:
                cells.append("error: " + s["error"][:40].replace("|", "/"))
            elif s.get("covered") is None:
                cells.append("- (" + "; ".join(s.get("failures") or [])[:60].replace("|", "/") + ")")
            else:
                e = s["worst_entry_error_s"]
                cells.append(f"{s['covered'] * 100:.2f}, {s['longest_gap_s']:.1f}, {_closest_text(s)}, "
                             f"{_landed_text(s)}, {'-' if e is None else f'{e:.2f}'}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def disagreements(results: dict[str, dict[str, dict]], cover_points: float = 2.0, closest_m: float = 10.0) -> list[str]:
    """Cells where the fake run does not predict the SITL run: coverage beyond `cover_points`
    percentage points, or the closest approach (3-D, least-margin sample) beyond `closest_m`."""
    out = []
    for name, row in results.items():
        real, fake = row.get("real scheduled"), row.get("fake scheduled")
        if not real or not fake or "error" in real or "error" in fake:
            continue
        if real.get("covered") is not None and fake.get("covered") is not None:
            d = 100 * (real["covered"] - fake["covered"])
            if abs(d) > cover_points:
                out.append(f"{name}: coverage SITL {100 * real['covered']:.2f} % vs fake {100 * fake['covered']:.2f} %")
        if real.get("closest_m") is not None and fake.get("closest_m") is not None:
            d = real["closest_m"] - fake["closest_m"]
            if abs(d) > closest_m:
                out.append(f"{name}: closest approach SITL {real['closest_m']:.1f} m ({_closest_text(real)}) vs fake "
                           f"{fake['closest_m']:.1f} m ({_closest_text(fake)})")
    return out


def table(results: dict[str, dict[str, dict]], runs=None) -> str:
    """Markdown table: one row per cell, coverage % / longest gap s / flown radius m / worst entry error s."""
    if runs is None:   # every run any cell has, in first-seen order
        runs = tuple(dict.fromkeys(k for row in results.values() for k in row))
    head = "| cell | planned R m | " + " | ".join(f"{r}: cover %, gap s, R m, entry err s" for r in runs) + " |"
    lines = [head, "|" + "---|" * (2 + len(runs))]
    for name, row in results.items():
        pr = next((v.get("planned_radius_m") for v in row.values() if v.get("planned_radius_m")), None)
        cells = []
        for r in runs:
            s = row.get(r)
            if not s:
                cells.append("not run")
            elif "error" in s:
                cells.append("error")
            elif s.get("covered") is None:
                cells.append("-")
            else:
                e = s["worst_entry_error_s"]
                cells.append(f"{s['covered'] * 100:.2f}, {s['longest_gap_s']:.1f}, {s['flown_radius_m']}, "
                             f"{'-' if e is None else f'{e:.2f}'}")
        lines.append(f"| {name} | {'-' if pr is None else f'{pr:.1f}'} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a whole number") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text}: expected at least 1")
    return v


def _seed(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seed {text!r}: expected a whole number") from None


def main(argv: list[str] | None = None) -> int:
    from convoy_mav.errors import ConvoyMavError
    from convoy_mav.lab.scenarios import MATRIX, random_cells

    ap = argparse.ArgumentParser(prog="python -m convoy_mav.lab.fidelity", description=__doc__.split("\n\n")[0])
    ap.add_argument("--fake-only", action="store_true", help="only the fake-vehicle columns (no SITL)")
    ap.add_argument("--cell", action="append", help="run only this cell (name as printed); repeatable")
    ap.add_argument("--run", action="append", choices=RUNS, help="fly only this run of each cell; repeatable")
    ap.add_argument("--random", type=_positive_int, metavar="K",
                    help="fly the first K cells of the randomized matrix (crew launch, late aircraft, landing) "
                    "instead of the fixed one")
    ap.add_argument("--seed", type=_seed, help="seed of the randomized matrix (default: drawn, and printed)")
    ap.add_argument("--list", action="store_true", help="print the cells (and their scenarios' key figures) without flying")
    ap.add_argument("--speedup", type=float, default=10.0, help="SITL speed-up (default 10)")
    ap.add_argument("--fake-speedup", type=float, default=25.0, help="fake-vehicle speed-up (default 25)")
    ap.add_argument("--json", metavar="FILE", help="also write the figures here")
    ap.add_argument("--keep-dir", metavar="DIR", help="keep every run's dry-run directory (report, telemetry, "
                    "plan) under DIR/<cell>/<run>")
    ap.add_argument("--compensation", choices=("on", "off"), default="on",
                    help="flown-radius compensation of the plans (scenario [autopilot] compensate_radius); "
                    "off: the runs are named '..., comp off'")
    ap.add_argument("--sim-param", action="append", default=[], metavar="NAME=VALUE",
                    help="extra fake-vehicle parameter (e.g. SIM_ARSPD_ERR=0.08); repeatable")
    ap.add_argument("--releases", nargs="+", metavar="RUN_DIR",
                    help="print each aircraft's launch, hold, release and join (own clock since T0) against the "
                    "plan, from kept dry-run directories (--keep-dir DIR/<cell>/<run>), instead of flying")
    ap.add_argument("--table-from", nargs="+", metavar="FILE",
                    help="print the table of saved --json figures instead of flying (later files add or "
                    "replace runs, e.g. the fake columns of a later run)")
    args = ap.parse_args(argv)
    extra = {}
    for kv in args.sim_param:
        k, sep, v = kv.partition("=")
        try:
            if not sep or not k.strip():
                raise ValueError
            extra[k.strip()] = float(v)
        except ValueError:
            print(f"--sim-param {kv!r}: expected NAME=NUMBER", file=sys.stderr)
            return 2
    if args.releases:
        for d in args.releases:
            try:
                rows = release_timeline(d)
            except (OSError, ValueError, KeyError) as exc:
                print(f"--releases {d}: not a kept dry-run directory ({type(exc).__name__}: {exc})", file=sys.stderr)
                return 2
            print(f"{d}: times s on each aircraft's own clock since T0 (planned / flown)")
            for r in rows:
                f = (lambda v: "-" if v is None else f"{float(v):.1f}")
                late = "-" if r.get("release_late_s") is None else f"{r['release_late_s']:+.1f}"
                print(f"  {r['aircraft']}: launch {f(r['planned_launch_s'])} / {f(r['armed_s'])}, hold reached "
                      f"{f(r['hold_s'])}, release {f(r['planned_release_s'])} / {f(r['released_s'])}"
                      f" ({late} s), "
                      f"join {f(r['planned_join_s'])} / {f(r['joined_s'])}")
        return 0
    if args.table_from:
        results: dict[str, dict] = {}
        heads, seeds = [], set()
        for f in args.table_from:
            try:
                doc = json.loads(Path(f).read_text())
                rows = doc["results"]
            except (OSError, ValueError, KeyError, TypeError) as exc:
                print(f"--table-from {f}: not a fidelity --json file ({type(exc).__name__}: {exc})", file=sys.stderr)
                return 2
            heads.append(f"{f}: {doc.get('date', '-')}, ArduPilot {doc.get('ardupilot_commit') or '-'}"
                         + (f", seed {doc['seed']}" if doc.get("seed") is not None else ""))
            if doc.get("seed") is not None:
                seeds.add(doc["seed"])
            for cell, row in rows.items():
                results.setdefault(cell, {}).update(row)
        print("; ".join(heads))
        if seeds:
            print(crew_table(results))
            for d in disagreements(results):
                print("disagree: " + d)
        else:
            print(table(results))
        return 0
    if args.seed is not None and not args.random:
        print("--seed: chooses the randomized matrix; give --random K too", file=sys.stderr)
        return 2
    seed = None
    if args.random:
        seed = args.seed if args.seed is not None else random.SystemRandom().randrange(1, 1_000_000)
        print(f"randomized matrix: seed {seed}, {args.random} cell(s)"
              + ("" if args.seed is not None else " (seed drawn: give --seed to fly these again)"), flush=True)
        cells = [c for c in random_cells(seed, args.random) if not args.cell or c.name in args.cell]
        runs = RANDOM_RUNS
    else:
        cells = [c for c in MATRIX if not args.cell or c.name in args.cell]
        runs = RUNS
    if args.cell and not cells:
        print(f"--cell: no cell named {', '.join(args.cell)} in this matrix", file=sys.stderr)
        return 2
    if args.fake_only:
        runs = tuple(r for r in runs if r.startswith("fake"))
    if args.run:
        runs = tuple(r for r in runs if r in args.run)
        if not runs:
            print(f"--run: none of {', '.join(args.run)} is a run of this matrix", file=sys.stderr)
            return 2
    if args.list:
        for c in cells:
            print(c.describe() if hasattr(c, "describe") else c.name)
        return 0
    binary = None
    if any(r.startswith("real") for r in runs):
        from convoy_mav.lab.arduplane import SitlBinary
        from convoy_mav.lab.netns import enter_private_netns

        try:
            binary = SitlBinary.from_env()
            if binary is None:
                print("ARDUPLANE is not set: name the ArduPlane SITL binary (or use --fake-only)", file=sys.stderr)
                return 2
            enter_private_netns()
        except ConvoyMavError as exc:
            print(f"fidelity: {exc}", file=sys.stderr)
            return 2
    results = {}

    def save() -> None:       # after every cell: a long benchmark stopped half-way keeps what it flew
        if not args.json:
            return
        cell_doc = {c.name: (c.as_dict() if hasattr(c, "as_dict") else asdict(c)) for c in cells}
        Path(args.json).write_text(json.dumps({"date": time.strftime("%Y-%m-%d"),
                                               "ardupilot_commit": binary.commit() if binary else None,
                                               "seed": seed, "runs": list(runs), "cells": cell_doc,
                                               "results": results}, indent=2) + "\n")

    for c in cells:
        if hasattr(c, "describe"):
            print(c.describe(), flush=True)
        results[c.name] = run_cell(c, runs, args.speedup, compensate=args.compensation == "on", sim_params=extra,
                                   keep_dir=Path(args.keep_dir) if args.keep_dir else None,
                                   fake_speedup=args.fake_speedup)
        save()
    print()
    print(f"fidelity benchmark, {time.strftime('%Y-%m-%d')}"
          + (f", ArduPilot {binary.commit() or 'unknown commit'}" if binary else "")
          + (f", randomized matrix seed {seed}" if seed is not None else ""))
    if seed is not None:
        print(crew_table(results, runs))
        for d in disagreements(results):
            print("disagree: " + d)
    else:
        print(table(results))
    save()
    return 0


if __name__ == "__main__":
    sys.exit(main())
