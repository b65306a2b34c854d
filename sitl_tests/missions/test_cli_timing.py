"""`convoy-mav plan --out DIR --timing release`: staging holds wait for the ground."""

import json
from pathlib import Path

from pymavlink import mavwp

from convoy_mav.cli import main

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
LOITER_UNLIM, LOITER_TURNS = 17, 18


def _commands(path: Path) -> list[int]:
    wp = mavwp.MAVWPLoader()
    wp.load(str(path))
    return [wp.wp(i).command for i in range(wp.count())]


def test_release_timing_from_the_cli(tmp_path, capsys, default_common):
    # the default launched all at T0 (missions/default.toml launches one every 30 s, which
    # defaults to release timing): mission timing by default, release when asked
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["plan", str(default_common), "--out", str(a)]) == 0
    assert main(["plan", str(default_common), "--out", str(b), "--timing", "release"]) == 0
    err = capsys.readouterr().err
    doc_a, doc_b = (json.loads((d / "plan.json").read_text()) for d in (a, b))
    assert doc_a["missions"]["timing"] == "mission" and doc_b["missions"]["timing"] == "release"
    # form (a): the staging hold is a LOITER_TURNS that ends by itself; form (b): an unlimited
    # loiter the ground releases by setting release_seq current
    assert LOITER_TURNS in _commands(a / "uav1.waypoints")
    cmds_b = _commands(b / "uav1.waypoints")
    assert cmds_b.count(LOITER_UNLIM) == 2 and LOITER_TURNS not in cmds_b
    sched = {s["name"]: s for s in doc_b["schedule"]}
    assert all(s["release_s"] is not None and s["release_seq"] is not None for s in sched.values())
    assert "launch point" in err      # the shared-launch warning reaches the user
