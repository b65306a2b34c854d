"""`python -m convoy_mav.lab.fidelity`: the fidelity benchmark, real ArduPlane SITL beside the fake vehicles.

For every cell of the matrix (lab.scenarios.MATRIX: field at sea level, 1,000 m and 2,500 m;
timing slack about 2 % and 15 %; calm and 6 m/s wind, SIM_WIND_SPD/SIM_WIND_DIR on the SITL),
flies the cell's scenario through `dryrun --connect` on ArduPlane SITL twice (`--start common`:
the missions' own timing; `--start scheduled`: this tool's start and phase keeping) and through the
fake-vehicle dry run (with the SITL's own artifact and parameters, lab.arduplane.SITL_LIKE_PARAMS, so
that like is compared with like), and prints coverage, longest gap, flown radius and the worst entry error
relative to the fleet side by side. Printed figures, not a test; needs ARDUPLANE (lab.arduplane).
`--fake-only` runs just the fake column (no SITL needed).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

RUNS = ("real common", "real scheduled", "fake common", "fake scheduled")


def summarise(rep: dict) -> dict:
    """The figures of one dry run report that the table shows."""
    cov = rep.get("coverage") or {}
    radii = [a["flown"]["mean_radius_m"] for a in rep.get("aircraft", []) if a.get("flown")]
    rel = [abs(a["relative_slot_error_s"]) for a in rep.get("aircraft", []) if a.get("relative_slot_error_s") is not None]
    return {"covered": cov.get("covered_fraction"), "longest_gap_s": cov.get("longest_gap_s"),
            "flown_radius_m": round(sum(radii) / len(radii), 1) if radii else None,
            "planned_radius_m": rep.get("planned", {}).get("turn_radius_m"),
            "worst_entry_error_s": round(max(rel), 2) if rel else None,
            "common_offset_s": (rep.get("timing") or {}).get("common_slot_offset_s"),
            "passed": bool(rep.get("passed")), "failures": rep.get("failures", [])[:3]}


def run_cell(cell, runs=RUNS, speedup: float = 10.0, log=print, compensate: bool = True,
             sim_params: dict | None = None, keep_dir: Path | None = None) -> dict[str, dict]:
    """Fly the runs of one cell; with keep_dir, each run's dry-run directory (report, telemetry,
    plan) is kept as keep_dir/<cell>/<run> to take an outlier apart afterwards."""
    from convoy_mav.dryrun.run import DryRunOptions, run_dryrun
    from convoy_mav.lab.arduplane import SITL_LIKE_PARAMS
    from convoy_mav.lab.scenarios import cell_toml
    from convoy_mav.lab.sitl_dryrun import fleet_for
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import load_scenario

    out: dict[str, dict] = {}
    quiet = lambda *a, **k: None  # noqa: E731
    with tempfile.TemporaryDirectory(prefix="convoy-mav-fidelity-") as tmp:
        sc = Path(tmp) / f"{cell.name}.toml"
        sc.write_text(cell_toml(cell, compensate=compensate))
        plan = make_plan(load_scenario(sc))
        for run in runs:
            where, start = run.split()
            t = time.monotonic()
            try:
                if where == "real":
                    with fleet_for(plan, speedup=speedup) as fleet:
                        rep = run_dryrun(sc, Path(tmp) / run.replace(" ", "-"),
                                         DryRunOptions(connect=tuple(fleet.endpoints), start=start), log=quiet)
                else:       # like with like: the fake flies the SITL's artifact and parameters
                    rep = run_dryrun(sc, Path(tmp) / run.replace(" ", "-"),
                                     DryRunOptions(start=start, sim_params={**SITL_LIKE_PARAMS, **(sim_params or {})}),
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


def _cell_text(s: dict) -> str:
    if "error" in s:
        return "error: " + s["error"][:60]
    if s.get("covered") is None:
        return "no coverage measured"
    e = s["worst_entry_error_s"]
    return (f"{s['covered'] * 100:6.2f} % gap {s['longest_gap_s']:5.1f} s R {s['flown_radius_m']} m "
            f"entry err {'-' if e is None else f'{e:.2f}'} s")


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


def main(argv: list[str] | None = None) -> int:
    from convoy_mav.lab.scenarios import MATRIX

    ap = argparse.ArgumentParser(prog="python -m convoy_mav.lab.fidelity", description=__doc__.split("\n\n")[0])
    ap.add_argument("--fake-only", action="store_true", help="only the fake-vehicle columns (no SITL)")
    ap.add_argument("--cell", action="append", help="run only this cell (name as printed); repeatable")
    ap.add_argument("--run", action="append", choices=RUNS, help="fly only this run of each cell; repeatable")
    ap.add_argument("--speedup", type=float, default=10.0, help="SITL speed-up (default 10)")
    ap.add_argument("--json", metavar="FILE", help="also write the figures here")
    ap.add_argument("--keep-dir", metavar="DIR", help="keep every run's dry-run directory (report, telemetry, "
                    "plan) under DIR/<cell>/<run>")
    ap.add_argument("--compensation", choices=("on", "off"), default="on",
                    help="flown-radius compensation of the plans (scenario [autopilot] compensate_radius); "
                    "off: the runs are named '..., comp off'")
    ap.add_argument("--sim-param", action="append", default=[], metavar="NAME=VALUE",
                    help="extra fake-vehicle parameter (e.g. SIM_ARSPD_ERR=0.08); repeatable")
    ap.add_argument("--table-from", nargs="+", metavar="FILE",
                    help="print the table of saved --json figures instead of flying (later files add or "
                    "replace runs, e.g. the fake columns of a later run)")
    args = ap.parse_args(argv)
    if args.table_from:
        results: dict[str, dict] = {}
        heads = []
        for f in args.table_from:
            doc = json.loads(Path(f).read_text())
            heads.append(f"{f}: {doc['date']}, ArduPilot {doc.get('ardupilot_commit') or '-'}")
            for cell, row in doc["results"].items():
                results.setdefault(cell, {}).update(row)
        print("; ".join(heads))
        print(table(results))
        return 0
    runs = tuple(r for r in RUNS if r.startswith("fake")) if args.fake_only else RUNS
    if args.run:
        runs = tuple(r for r in runs if r in args.run)
    cells = [c for c in MATRIX if not args.cell or c.name in args.cell]
    binary = None
    if not args.fake_only:
        from convoy_mav.lab.arduplane import SitlBinary
        from convoy_mav.lab.netns import enter_private_netns

        binary = SitlBinary.from_env()
        if binary is None:
            print("ARDUPLANE is not set: name the ArduPlane SITL binary (or use --fake-only)", file=sys.stderr)
            return 2
        enter_private_netns()
    results = {}
    for c in cells:
        extra = {kv.split("=", 1)[0]: float(kv.split("=", 1)[1]) for kv in args.sim_param}
        results[c.name] = run_cell(c, runs, args.speedup, compensate=args.compensation == "on", sim_params=extra,
                                   keep_dir=Path(args.keep_dir) if args.keep_dir else None)
    print()
    print(f"fidelity benchmark, {time.strftime('%Y-%m-%d')}"
          + (f", ArduPilot {binary.commit() or 'unknown commit'}" if binary else ""))
    print(table(results))
    if args.json:
        Path(args.json).write_text(json.dumps({"date": time.strftime("%Y-%m-%d"),
                                               "ardupilot_commit": binary.commit() if binary else None,
                                               "cells": {c.name: asdict(c) for c in cells},
                                               "results": results}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
