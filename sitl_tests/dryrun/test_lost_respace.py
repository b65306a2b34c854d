"""An aircraft taken out mid-watch (issue 18), rehearsed on the fake fleet with `dryrun --lose`:
start finds it lost within a lap, says so, re-spaces the others evenly by airspeed, and the
convoy gets what the paper allows for the k left -- continuous when their dwells still fill a
lap (the bundled default: 5 x 8.18 s > 33 s), within 2 points of k x dwell / lap otherwise."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pymavlink import mavutil

from convoy_mav.cli import main
from convoy_mav.control.fleet import LOST_WALL_S

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
LOSS_AT_S = 400.0


def _run(tmp_path, capsys, *lose: str, land: bool = False):
    out = tmp_path / "dry"
    args = ["dryrun", str(MISSIONS / "default.toml"), "--out", str(out), "--speedup", "25", "--laps", "3"]
    for name in lose:
        args += ["--lose", f"{name}={LOSS_AT_S:g}"]
    rc = main(args + ([] if land else ["--no-land"]))
    text = capsys.readouterr().out
    return rc, json.loads((out / "report.json").read_text()), text, out


@pytest.mark.timeout(420)
def test_one_taken_out_is_found_the_rest_re_space_and_the_convoy_stays_covered(tmp_path, capsys):
    rc, rep, text, out = _run(tmp_path, capsys, "uav3", land=True)
    assert rc == 0 and rep["passed"], rep["failures"]
    lap = rep["planned"]["lap_s"]
    al = rep["coverage"]["after_loss"]
    assert al["taken_out"] == ["uav3"] and al["flying"] == 5 and al["respaced"]
    t_found = al["found_lost"]["uav3"][0]
    # found silent a quarter lap after (8 s), and LOST_WALL_S of our wall clock (37.5 s at 25x),
    # looked for 4 times a wall second (6 s at 25x)
    assert LOSS_AT_S < t_found <= LOSS_AT_S + max(lap / 4, 25 * LOST_WALL_S) + 25 * 0.25 + 3.0, t_found
    line = next(x for x in text.splitlines() if x.startswith("re-spacing the 5 still flying"))
    assert "6.4 s apart" in line or "6.6 s apart" in line, line
    # continuous again within a lap of being found, and over the whole window after
    c = rep["coverage"]
    assert c["continuous_from_s"] <= t_found + lap, (c["continuous_from_s"], t_found)
    assert c["covered_fraction"] >= 0.999 and c["longest_gap_s"] <= 0.5
    # the entries of the five are lap / 5 apart now, not the plan's lap / 6
    sp = c["entry_spacing_s"]
    assert abs(sp["planned"] - 6.4) <= 0.3 and abs(sp["min"] - sp["planned"]) <= 1.0 \
        and abs(sp["max"] - sp["planned"]) <= 1.0, sp
    assert rep["separation"]["separated"]
    # the lost one is sent nothing (not sent home); the others land
    land = rep["landing"]
    assert sorted(a["name"] for a in land["aircraft"]) == ["uav1", "uav2", "uav4", "uav5", "uav6"]
    assert all(a["landed"] for a in land["aircraft"])
    # and the tlog says uav3 went silent at the loss: no position from sysid 3 after it
    log = mavutil.mavlink_connection(str(out / "telemetry.tlog"))
    last = {}
    while (m := log.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        last[m.get_srcSystem()] = m.time_boot_ms / 1000.0
    assert last[3] < min(v for k, v in last.items() if k != 3)
    assert "taken out: uav3" in (out / "report.md").read_text()


@pytest.mark.timeout(300)
def test_two_taken_out_of_six_re_space_to_the_paper_bound_for_four(tmp_path, capsys):
    rc, rep, text, _out = _run(tmp_path, capsys, "uav2", "uav5")
    assert rc == 0 and rep["passed"], rep["failures"]
    al = rep["coverage"]["after_loss"]
    assert al["flying"] == 4 and al["respaced"]
    # the paper: four see the convoy at most 4 x dwell per lap
    bound = 4 * rep["planned"]["dwell_s"] / rep["planned"]["lap_s"]
    assert abs(al["paper_bound"] - min(1.0, bound)) <= 0.005
    assert al["paper_bound"] - 0.02 <= rep["coverage"]["covered_fraction"] <= al["paper_bound"] + 0.005
    assert "at best 99.0 % with 4 (the paper's bound, k < N)" in text
    assert rep["separation"]["separated"]


def test_lose_names_an_aircraft_of_the_plan(tmp_path, capsys):
    rc = main(["dryrun", str(MISSIONS / "default.toml"), "--out", str(tmp_path / "d"), "--lose", "uav9=400",
               "--no-land"])
    err = capsys.readouterr().err
    assert rc == 2 and "--lose uav9: not an aircraft of the plan" in err and "Traceback" not in err
    assert not (tmp_path / "d").exists()
