"""`dryrun --start common` (the missions' own timing), plan directories flown as they are, and the
options that belong to one kind of vehicle only. Real UDP sockets on 127.0.0.1 to fake vehicles."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from convoy_mav.cli import main

MISSIONS = Path(__file__).resolve().parents[2] / "missions"

pytestmark = pytest.mark.timeout(240)


def test_common_start_flies_the_missions_own_timing_and_steers_nothing(tmp_path, capsys, default_common):
    # default.toml launches one every 30 s and refuses --start common: the same scenario launched at T0
    out = tmp_path / "common"
    rc = main(["dryrun", str(default_common), "--out", str(out), "--start", "common", "--laps", "2", "--no-land"])
    rep = json.loads((out / "report.json").read_text())
    assert rc == 0 and rep["passed"], rep["failures"]
    assert rep["flown"]["start"] == "common" and rep["flown"]["keep_phase"] is False
    assert rep["options"]["start"] == "common" and rep["options"]["keep_phase"] is False
    assert rep["flown"]["vehicles"] == "fake" and len(rep["flown"]["connections"]) == 6
    assert all(a["started"] for a in rep["aircraft"])
    md = (out / "report.md").read_text()
    assert "switched to their missions at one instant" in md and "fake vehicles started by the dry run" in md
    # the missions alone, no correction: entries still spaced as planned within the handoff slack
    assert max(abs(a["relative_slot_error_s"]) for a in rep["aircraft"]) <= rep["timing"]["handoff_slack_s"]
    # the start skew is measured from the take-off rolls, and all but its 1x share taken out
    k = rep["start_skew"]
    assert k["time_scale"] > 1.5 and k["spread_left_s"] <= k["spread_s"] / k["time_scale"] * 1.05 + 1e-3
    assert all("start_skew_s" in a for a in rep["aircraft"]) and "take-off rolls began" in md


def test_a_plan_directory_is_flown_as_it_is(tmp_path):
    plan_dir = tmp_path / "plan"
    assert main(["plan", str(MISSIONS / "wide_sensor.toml"), "--out", str(plan_dir)]) == 0
    before = {p.name: p.read_bytes() for p in plan_dir.iterdir() if p.is_file()}
    out = tmp_path / "run"
    rc = main(["dryrun", str(plan_dir), "--out", str(out), "--laps", "2", "--start", "common", "--no-land"])
    assert rc == 0
    # the very files that were given were uploaded, and the given directory is untouched
    for name in ("plan.json", *[n for n in before if n.endswith(".waypoints")]):
        assert (out / "plan" / name).read_bytes() == before[name]
    assert {p.name: p.read_bytes() for p in plan_dir.iterdir() if p.is_file()} == before


def _exit_code(argv: list[str]) -> int:
    """main()'s exit code, or argparse's (it exits with 2 on a bad argument)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


@pytest.mark.parametrize("args, words", [
    (["--start", "common", "--timing", "release"], "--start common"),
    (["--start", "common", "--late", "uav2=5"], "--late"),
    (["--connect", "tcp:127.0.0.1:1", "--loss", "0.1"], "--loss"),
    (["--connect", "tcp:127.0.0.1:1", "--sim-param", "SIM_PITOT_SITL=1"], "--sim-param"),
    (["--sim-param", "SIM_PITOT_SITL"], "NAME=NUMBER"),
    (["--start", "sideways"], "--start"),
])
def test_options_that_do_not_fit_are_one_line_errors_and_nothing_is_written(tmp_path, capsys, args, words):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("old result")
    rc = _exit_code(["dryrun", str(MISSIONS / "default.toml"), "--out", str(out), *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and words in err[0], err
    assert (out / "keep.txt").read_text() == "old result"


def test_dryrun_connect_flies_vehicles_the_user_runs(tmp_path, capsys):
    """`--connect`: vehicles already running (here a fake fleet this test starts, as a user would
    start a SITL); the dry run waits until they are ready to arm, then flies them."""
    from convoy_mav.sim.fleet import Fleet

    # just powered on: no GPS fix, no home, pre-arm checks failing for 20 vehicle seconds
    with Fleet(count=1, autopilot="ardupilot", home=(-35.363262, 149.165237, 584.0), speedup=5.0,
               boot_s=20.0) as fleet:
        conns = [x for ep in fleet.endpoints for x in ("--connect", ep)]
        rc = main(["dryrun", str(MISSIONS / "wide_sensor.toml"), *conns, "--out", str(tmp_path / "out"),
                   "--laps", "1", "--start", "common", "--no-land"])
        held = fleet.vehicles[0].mission
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert rc == 0 and rep["passed"], rep["failures"]
    assert rep["flown"]["vehicles"] == "connected" and rep["flown"]["connections"] == fleet.endpoints
    assert rep["flown"]["ready"]["uav1"]["sysid"] == 1 and rep["flown"]["ready"]["uav1"]["autopilot"] == "ardupilot"
    assert rep["options"]["speedup"] is None           # the vehicles' own clock, measured
    said = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("uav1: ")]
    assert said[0].startswith("uav1: waiting for a GPS fix") and said[-1] == "uav1: ready to arm", said
    from convoy_mav.formats import waypoints
    sent = waypoints.loads((tmp_path / "out" / "plan" / "uav1.waypoints").read_text())
    assert len(held) == len(sent) and [h.command for h in held][1:] == [i.command for i in sent][1:]
    assert rep["coverage"]["covered_fraction"] >= 0.99
