"""Three slots each relieved in flight on ArduPlane SITL (sitl_tests/data/arduplane/relief-three:
the plan directory the dry run re-planned for SITL, and what it measured): every swap done,
100.00 % covered, no gap, each pair separated by layer, the relieved landed. The fake fleet,
flying the same plan directory, must predict the coverage within 2 points and fly every swap,
each relief on its slot within two laps of when SITL's was (issue 18)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from convoy_mav.cli import main

DATA = Path(__file__).resolve().parents[1] / "data" / "arduplane" / "relief-three"


@pytest.mark.timeout(300)
def test_fake_fleet_predicts_the_sitl_reliefs(tmp_path):
    sitl = json.loads((DATA / "sitl.json").read_text())
    assert sitl["passed"] and len(sitl["swaps"]) == 3
    out = tmp_path / "dry"
    rc = main(["dryrun", str(DATA / "plan"), "--out", str(out), "--speedup", "25", "--no-land"])
    rep = json.loads((out / "report.json").read_text())
    assert rc == 0 and rep["passed"], rep["failures"]
    assert abs(rep["coverage"]["covered_fraction"] - sitl["covered_fraction"]) <= 0.02
    lap = rep["planned"]["flown_lap_s"]
    fake = {w["relief"]: w for w in rep["relief"]["swaps"]}
    for w in sitl["swaps"]:
        f = fake[w["relief"]]
        assert f["leave_s"] is not None and f["gap_s"] == 0.0 and f["closest"]["separated"]
        assert abs(f["on_slot_s"] - w["on_slot_s"]) <= 2 * lap, (w["relief"], f["on_slot_s"], w["on_slot_s"])


LOSE = Path(__file__).resolve().parents[1] / "data" / "arduplane" / "relief-lose"


@pytest.mark.timeout(300)
def test_fake_fleet_predicts_a_spare_flying_a_lost_slot_on_sitl(tmp_path):
    # uav2's SITL killed at +450 s: its slot's relief took off at once as its spare, flew the slot
    # from +715 s (planned +852 s), the convoy continuous again from +741 s; 92.76 % over the window
    sitl = json.loads((LOSE / "sitl.json").read_text())
    assert sitl["passed"] and sitl["after_loss"]["taken_out"] == ["uav2"]
    out = tmp_path / "dry"
    rc = main(["dryrun", str(LOSE / "plan"), "--out", str(out), "--speedup", "25", "--no-land", "--lose", "uav2=450"])
    rep = json.loads((out / "report.json").read_text())
    assert rc == 0 and rep["passed"], rep["failures"]
    assert abs(rep["coverage"]["covered_fraction"] - sitl["covered_fraction"]) <= 0.02
    lap = rep["planned"]["flown_lap_s"]
    spare = next(w for w in rep["relief"]["swaps"] if w["relief"] == "uav2-2")
    want = next(w for w in sitl["swaps"] if w["relief"] == "uav2-2")
    # (the fake's holds phase more slowly onto the beat: its spare may wait a lap more than SITL's)
    assert spare["relieved_lost"] and abs(spare["on_slot_s"] - want["on_slot_s"]) <= 2 * lap
    assert abs(rep["coverage"]["continuous_from_s"] - sitl["continuous_from_s"]) <= 3 * lap
