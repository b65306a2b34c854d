"""report.md as a person reads it, from real dry runs on fake vehicles over MAVLink: options in a
table with units, figures rounded, no Python dict/list/None reprs (it printed
`options: {'speedup': 25.0, ...}` and `[-59.81110852920865, 26.483429346106774] m`)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from convoy_mav.cli import main

MISSIONS = Path(__file__).resolve().parents[2] / "missions"

RAW = {"a Python dict": re.compile(r"\{'|': "), "a Python list or tuple": re.compile(r"[\[(]-?\d+\.\d+, "),
       "None": re.compile(r"\bNone\b"), "an unrounded figure": re.compile(r"\d\.\d{4,}"),
       "a negative zero": re.compile(r"-0\.0+\b(?!\d)"), "True/False": re.compile(r"\b(True|False)\b")}


@pytest.mark.timeout(240)
@pytest.mark.parametrize("scenario", ["default", "wide_sensor"])
def test_report_md_has_an_options_table_rounded_figures_and_no_reprs(tmp_path, capsys, scenario, default_common):
    out = tmp_path / scenario
    # --start common: all at T0 (missions/default.toml launches one every 30 s)
    src = default_common if scenario == "default" else MISSIONS / f"{scenario}.toml"
    rc = main(["dryrun", str(src), "--out", str(out), "--laps", "1", "--start", "common",
               "--no-land"])
    rep = json.loads((out / "report.json").read_text())
    assert rc == 0 and rep["passed"], rep["failures"]
    md = (out / "report.md").read_text()
    for what, pat in RAW.items():
        m = pat.search(md)
        assert m is None, f"report.md shows {what}: {md[max(0, m.start() - 80):m.end() + 80]!r}"
    assert capsys.readouterr().out.count(md.splitlines()[0]) == 1     # the CLI prints the same report
    lines = md.splitlines()
    i = lines.index("### Options")
    assert lines[i + 2:i + 4] == ["| option | value |", "|---|---|"]
    rows = []
    for ln in lines[i + 4:]:
        if not ln.startswith("| "):
            break
        rows.append(re.fullmatch(r"\| (.+?) \| (.+) \|", ln).groups())
    table = dict(rows)
    assert table["speed-up"] == "25x (vehicle seconds per wall second)"
    assert table["coverage window"] == "1 lap, after 1 settle lap"
    assert table["link faults"] == "loss 0 %, duplicate 0 %, reorder 0 %"
    assert table["start"] == "common" and table["phase keeping"] == "off" and table["random seed"] == "0"
    lo, hi = rep["planned"]["radius_error_m"]
    assert f"flown-radius margin R {lo:+.1f} to {hi:+.1f} m" in md
    assert "- convoy ground 584.0 m AMSL, launch 584.0 m AMSL" in md        # given: no note
    if scenario == "wide_sensor":          # one aircraft on one circle: nothing to hand off
        assert "dwell unbounded (one circle covers) per lap" in md and "smallest handoff overlap none (no handoff)" in md
        assert "entry spacing not measured, fewer than two entries" in md
