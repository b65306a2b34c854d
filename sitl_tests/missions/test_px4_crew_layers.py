"""A PX4 crew launch keeps each aircraft on its own hold layer on the circle too (missions.build.
circle_alt_m): PX4 descends at 2 m/s and takes a waypoint only within 10 m of its height, so the
descending release legs of the plan before were flown 17-36 s late on PX4 SIH, two aircraft 1.7 m
apart (lab README; the fake PX4 now flies those legs as SIH did, sim_air/test_px4_descent.py)."""

import json
from pathlib import Path

import pytest
from pymavlink import mavwp

from convoy_mav.cli import main

PX4 = Path(__file__).resolve().parents[2] / "missions" / "px4.toml"
NAV_WAYPOINT, NAV_LOITER_UNLIM = 16, 17


def _crew(tmp_path) -> Path:
    sc = tmp_path / "px4-crew.toml"
    sc.write_text(PX4.read_text().replace("alt_amsl_m = 488.0\n", "alt_amsl_m = 488.0\ninterval_s = 30.0\n", 1))
    return sc


def test_px4_crew_legs_are_level_and_the_circle_layered(tmp_path, capsys):
    out = tmp_path / "p"
    assert main(["plan", str(_crew(tmp_path)), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "descend on the leg" not in err and "not yet safe" not in err
    doc = json.loads((out / "plan.json").read_text())
    sched = {r["name"]: r for r in doc["schedule"]}
    circle_alts = []
    for a in doc["aircraft"]:
        w = mavwp.MAVWPLoader()
        w.load(str(out / f"{a['name']}.waypoints"))
        items = [w.wp(i) for i in range(w.count())]
        hold = items[sched[a["name"]]["release_seq"] - 1]         # the staging loiter before the join
        join = items[sched[a["name"]]["release_seq"]]
        circle = items[sched[a["name"]]["release_seq"] + 1]
        assert (hold.command, join.command, circle.command) == (NAV_LOITER_UNLIM, NAV_WAYPOINT, NAV_LOITER_UNLIM)
        assert join.z == hold.z == circle.z, a["name"]              # level from the hold onto the circle
        circle_alts.append(circle.z)
    # one 40 m layer each (min_vertical_separation_m 30 + 2 x 5 m tolerance), the lowest at the plan's
    assert sorted(circle_alts) == pytest.approx([80.0, 120.0, 160.0, 200.0])
    by_phase = doc["separation"]["by_phase"]
    assert doc["separation"]["separated"] and by_phase["circle"]["vertical_m"] >= 39.0


def test_px4_common_start_keeps_one_circle_altitude(tmp_path, capsys):
    out = tmp_path / "p"
    assert main(["plan", str(PX4), "--out", str(out)]) == 0
    doc = json.loads((out / "plan.json").read_text())
    alts = set()
    for a in doc["aircraft"]:
        w = mavwp.MAVWPLoader()
        w.load(str(out / f"{a['name']}.waypoints"))
        alts |= {w.wp(i).z for i in range(w.count()) if w.wp(i).command == NAV_LOITER_UNLIM}
    assert 80.0 in alts


@pytest.mark.timeout(300)
def test_px4_crew_dry_run_on_the_fake_px4_is_covered_and_separated(tmp_path):
    out = tmp_path / "dry"
    rc = main(["dryrun", str(_crew(tmp_path)), "--out", str(out), "--speedup", "20", "--laps", "3", "--no-land"])
    rep = json.loads((out / "report.json").read_text())
    assert rc == 0 and rep["passed"], rep["failures"]
    assert rep["coverage"]["covered_fraction"] >= 0.999
    s = rep["separation"]
    assert s["separated"] and s["by_phase"]["join"] is not None
