"""Two of six taken out on ArduPlane SITL (sitl_tests/data/arduplane/lost-two: the plan directory
the dry run re-planned for SITL, and what it measured): the four left re-spaced to lap / 4 and
covered 93.02 %, the paper's bound for four being 93.0 %. The fake fleet, flying the same plan
directory with the same two taken out, must predict it within 2 points (issue 18)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from convoy_mav.cli import main

DATA = Path(__file__).resolve().parents[1] / "data" / "arduplane" / "lost-two"


@pytest.mark.timeout(300)
def test_fake_fleet_predicts_sitl_coverage_with_two_taken_out(tmp_path):
    sitl = json.loads((DATA / "sitl.json").read_text())
    assert sitl["passed"] and sitl["after_loss"]["flying"] == 4
    out = tmp_path / "dry"
    rc = main(["dryrun", str(DATA / "plan"), "--out", str(out), "--speedup", "25", "--laps", "4", "--no-land",
               "--lose", "uav2=400", "--lose", "uav5=400"])
    rep = json.loads((out / "report.json").read_text())
    assert rc == 0 and rep["passed"], rep["failures"]
    al = rep["coverage"]["after_loss"]
    assert al["flying"] == 4 and al["respaced"]
    assert al["paper_bound"] == pytest.approx(sitl["after_loss"]["paper_bound"], abs=0.001)
    assert abs(rep["coverage"]["covered_fraction"] - sitl["covered_fraction"]) <= 0.02
    sp = rep["coverage"]["entry_spacing_s"]
    assert sp["planned"] == pytest.approx(sitl["entry_spacing_s"]["planned"], abs=0.2)
