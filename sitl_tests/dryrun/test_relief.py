"""Relief in flight (issue 18) on the fake fleet: `dryrun missions/relief.toml` plans three slots
each relieved once (a relief is a vehicle of its own, one layer apart), and the dry run flies
every swap: the relieved one leaves only after its relief was measured on the slot for a lap,
the convoy stays covered through every swap, the pair stays separated, and everyone lands."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pymavlink import mavwp

from convoy_mav.cli import main

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def test_the_plan_writes_each_relief_as_its_slots_flight_laps_later_one_layer_apart(tmp_path, capsys):
    out = tmp_path / "plan"
    assert main(["plan", str(MISSIONS / "relief.toml"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    doc = json.loads((out / "plan.json").read_text())
    acs = {a["name"]: a for a in doc["aircraft"]}
    assert sorted(acs) == ["uav1", "uav1-2", "uav2", "uav2-2", "uav3", "uav3-2"]
    assert sorted(a["sysid"] for a in acs.values()) == [1, 2, 3, 4, 5, 6]
    sched = {r["name"]: r for r in doc["schedule"]}
    lap = doc["missions"]["lap_s"]
    for n in ("uav1", "uav2", "uav3"):
        r, base = acs[f"{n}-2"], acs[n]
        assert r["relieves"] == n and r["slot"] == n and r["layer_up_m"] >= 30.0
        shift = sched[f"{n}-2"]["first_entry_s"] - sched[n]["first_entry_s"]
        laps = shift / (base["timeline"]["entry_times_s"][1] - base["timeline"]["entry_times_s"][0])
        assert abs(laps - round(laps)) < 1e-3 and laps >= 10, laps          # the slot's own phase
        # the mission file, read back by pymavlink: the circle and its join one layer up, the rest as the slot's
        wp, wr = mavwp.MAVWPLoader(), mavwp.MAVWPLoader()
        wp.load(str(out / base["files"]["waypoints"]))
        wr.load(str(out / r["files"]["waypoints"]))
        loit = [i for i in range(wp.count()) if wp.wp(i).command == 17]
        circle = loit[-1]
        assert wr.wp(circle).z == pytest.approx(wp.wp(circle).z + r["layer_up_m"])
        assert [wr.wp(i).z for i in range(circle - 1)] == [wp.wp(i).z for i in range(circle - 1)]
        assert wr.wp(wr.count() - 1).command == 21 and wr.wp(wr.count() - 1).z == wp.wp(wp.count() - 1).z
    assert doc["relief"]["separation"]["separated"] and "reliefs    separated in every phase" in text
    assert abs(lap - 33.1) < 0.5


@pytest.mark.timeout(420)
def test_every_swap_is_flown_covered_separated_and_everyone_lands(tmp_path, capsys):
    out = tmp_path / "dry"
    rc = main(["dryrun", str(MISSIONS / "relief.toml"), "--out", str(out), "--speedup", "25"])
    text = capsys.readouterr().out
    rep = json.loads((out / "report.json").read_text())
    assert rc == 0 and rep["passed"], rep["failures"]
    lap = rep["planned"]["flown_lap_s"]
    swaps = rep["relief"]["swaps"]
    assert rep["relief"]["done"] == 3 and len(swaps) == 3
    for w in swaps:
        # measured on the slot for a whole lap before the relieved one was sent home, at its leave point
        assert w["leave_s"] - w["on_slot_s"] >= lap - 0.5, w
        assert w["command"] == "MAV_CMD_DO_LAND_START" and w["relieved_landed"] and w["gap_s"] == 0.0
        c = w["closest"]
        assert c["separated"] and (c["horizontal_m"] >= 50.0 or c["vertical_m"] >= 30.0), c
    c = rep["coverage"]
    # the window runs through every swap and a lap after the last
    assert rep["window_s"][1] >= max(w["leave_s"] for w in swaps) + lap - 1.0
    assert c["covered_fraction"] >= 0.999 and c["longest_gap_s"] <= 0.5
    assert rep["separation"]["separated"]
    landed = {a["name"] for a in rep["landing"]["aircraft"] if a["landed"]}
    assert landed == {"uav1-2", "uav2-2", "uav3-2"}        # the relieved came home during the watch
    md = (out / "report.md").read_text()
    assert "## Reliefs in flight" in md and "3 of 3 swaps done" in md


@pytest.mark.timeout(300)
def test_a_lost_aircraft_gets_its_slots_relief_launched_as_its_spare(tmp_path, capsys):
    # issue 18: "a spare -- held or on the ground -- is released or launched into its slot": the
    # relief of the lost one's slot takes off at once, is released on the first beat it can make
    # (whole laps before its planned one: the same slot), and the fleet is whole again
    out = tmp_path / "dry"
    rc = main(["dryrun", str(MISSIONS / "relief.toml"), "--out", str(out), "--speedup", "25", "--no-land",
               "--lose", "uav2=450"])
    text = capsys.readouterr().out
    rep = json.loads((out / "report.json").read_text())
    assert rc == 0 and rep["passed"], rep["failures"]
    assert "uav2-2 launches now as the spare of uav2's slot (its relief)" in text
    assert "the fleet is whole again: back to the plan's slots" in text
    w = next(w for w in rep["relief"]["swaps"] if w["relief"] == "uav2-2")
    lap = rep["planned"]["flown_lap_s"]
    assert w["relieved_lost"] and w["on_slot_s"] <= w["planned_on_slot_s"] - lap, w     # laps sooner
    c = rep["coverage"]
    assert c["continuous_from_s"] <= w["on_slot_s"] + lap, (c["continuous_from_s"], w["on_slot_s"])
    # before it came, the two left re-spaced: at least the paper's bound for two
    assert c["covered_fraction"] >= rep["coverage"]["after_loss"]["paper_bound"] - 0.02
    # the other two slots' swaps were still flown as planned
    others = [x for x in rep["relief"]["swaps"] if x["relief"] != "uav2-2"]
    assert all(x["leave_s"] is not None and x["leave_s"] - x["on_slot_s"] >= lap - 0.5 for x in others)


@pytest.mark.timeout(200)
def test_watch_s_rehearses_another_watch_length_of_the_scenario(tmp_path, capsys):
    # a watch a minute long needs no relief: the plan says so, and the dry run flies the three
    out = tmp_path / "dry"
    rc = main(["dryrun", str(MISSIONS / "relief.toml"), "--out", str(out), "--watch-s", "60", "--no-land"])
    capsys.readouterr()
    rep = json.loads((out / "report.json").read_text())
    doc = json.loads((out / "plan" / "plan.json").read_text())
    assert rc == 0 and rep["passed"], rep["failures"]
    assert doc["relief"]["watch_end_s"] - doc["relief"]["watch_start_s"] == pytest.approx(60.0, abs=0.2)
    assert doc["relief"]["reliefs"] == 0 and len(doc["aircraft"]) == 3 and "relief" not in rep
    # bad input: one line naming the option, nothing written
    for args, want in ((["--watch-s", "0"], "--watch-s: 0.0; expected seconds > 0"),
                       (["--watch-s", "600", str(MISSIONS / "default.toml")], "--watch-s: the scenario gives no "
                                                                               "[aircraft] endurance_s")):
        scen = args[2] if len(args) > 2 else str(MISSIONS / "relief.toml")
        rc = main(["dryrun", scen, "--out", str(tmp_path / "bad"), *args[:2]])
        err = capsys.readouterr().err
        assert rc == 2 and want in err and "Traceback" not in err, err
        assert not (tmp_path / "bad").exists()
