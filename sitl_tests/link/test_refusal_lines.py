"""A refusal with several reasons, through the real CLI against fake vehicles on 127.0.0.1: the
headline, then one line per aircraft and reason (it was one very long line), exit code 2, no
traceback; the library's PrecheckError keeps the reasons apart and str() one line."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from convoy_mav.cli import main
from convoy_mav.export import write_plan_dir
from convoy_mav.link.errors import PrecheckError
from convoy_mav.link.upload import upload_fleet
from convoy_mav.plan import make_plan
from convoy_mav.scenario import load_scenario
from convoy_mav.sim.fleet import Fleet

REPO = Path(__file__).resolve().parents[2]


def _ardupilot_plan(tmp_path: Path, count: int = 2) -> Path:
    sc = load_scenario(REPO / "missions" / "default.toml")
    sc = dataclasses.replace(sc, aircraft=dataclasses.replace(sc.aircraft, count=count,
                                                              sysids=tuple(range(1, count + 1))))
    write_plan_dir(make_plan(sc), tmp_path / "plan")
    return tmp_path / "plan"


@pytest.mark.timeout(90)
def test_two_reasons_are_two_lines_under_one_headline(tmp_path, capsys):
    pdir = _ardupilot_plan(tmp_path)
    # the plan is for ArduPlane; the two vehicles answer as PX4: one reason per aircraft
    with Fleet(count=2, autopilot="px4") as fleet:
        conns = [x for ep in fleet.endpoints for x in ("--connect", ep)]
        for command in ("upload", "start"):
            rc = main([command, str(pdir), *conns])
            cap = capsys.readouterr()
            err = cap.err.rstrip("\n").splitlines()
            assert rc == 2 and "Traceback" not in cap.err, cap.err
            assert err[0] == f"convoy-mav {command}: error: nothing was sent (2 reasons):", err
            assert len(err) == 3, err
            assert err[1].lower().startswith("  uav1 (sysid 1): heartbeat autopilot is px4"), err
            assert err[2].lower().startswith("  uav2 (sysid 2): heartbeat autopilot is px4"), err
        with pytest.raises(PrecheckError) as info:
            upload_fleet(pdir, list(fleet.endpoints), progress=False)
    exc = info.value
    assert len(exc.reasons) == 2 and exc.headline == "nothing was sent"
    assert "\n" not in str(exc) and str(exc) == "nothing was sent: " + "; ".join(exc.reasons)
    assert exc.lines() == ["nothing was sent (2 reasons):", *exc.reasons]


@pytest.mark.timeout(60)
def test_one_reason_stays_one_line(tmp_path, capsys):
    pdir = _ardupilot_plan(tmp_path, count=1)
    with Fleet(count=1, autopilot="px4") as fleet:
        rc = main(["upload", str(pdir), "--connect", fleet.endpoints[0]])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert err[0].startswith("convoy-mav upload: error: nothing was sent: uav1 (sysid 1): HEARTBEAT autopilot is px4"), err
