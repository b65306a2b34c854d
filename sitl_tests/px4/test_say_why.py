"""`upload` and `start` report a PX4 refusal in the vehicle's own words, once, and stop trying
(fake PX4 vehicles, which refuse as PX4 SITL did: sitl_tests/data/px4/feasibility.json)."""

from __future__ import annotations

import io
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "link"))

from link_peers import make_plan_dir, make_start_plan_dir  # noqa: E402

from convoy_mav.formats import waypoints  # noqa: E402
from convoy_mav.control.fleet import start_fleet  # noqa: E402
from convoy_mav.link.upload import upload_fleet  # noqa: E402
from convoy_mav.sim.fleet import Fleet  # noqa: E402
from convoy_mav.sim.protocol import WireItem  # noqa: E402


def _strip_landing(path: Path) -> None:
    items = waypoints.loads(path.read_text())
    assert [i.command for i in items[-2:]] == [16, 21]
    path.write_text(waypoints.dumps(items[:-2]))


@pytest.mark.timeout(60)
def test_upload_reports_px4s_refusal_and_does_not_retry(tmp_path):
    plan = make_plan_dir(tmp_path / "plan", [("uav1", 1), ("uav2", 2)], "px4")
    _strip_landing(plan / "uav1.waypoints")              # what convoy-mav sent before issue 11
    with Fleet(count=2, autopilot="px4") as fleet:
        rep = upload_fleet(plan, fleet.endpoints, progress=False)
        by = {o.name: o for o in rep.outcomes}
        assert not rep.ok
        assert by["uav1"].status == "failed" and by["uav1"].attempts == 1
        assert '"Mission rejected: Landing waypoint/pattern required"' in by["uav1"].reason
        assert "mission_state NO_MISSION" in by["uav1"].reason
        assert by["uav1"].holds.startswith("its previous mission (0 items)")
        assert fleet.vehicles[0].mission == []            # restored: PX4 held nothing before
        assert by["uav2"].status == "verified"            # the good mission is unaffected
        assert fleet.vehicles[1].mission_rejection is None
    line = next(r for r in rep.table().splitlines() if r.startswith("uav1"))
    assert "Landing waypoint/pattern required" in line


@pytest.mark.timeout(60)
def test_start_reports_a_denied_mission_start_once_and_stops(tmp_path):
    plan = make_start_plan_dir(tmp_path / "plan", n=2, autopilot="px4")
    out = io.StringIO()
    with Fleet(count=2, autopilot="px4", speedup=5.0) as fleet:
        for v in fleet.vehicles:                          # no landing: PX4's check refuses it
            items = waypoints.loads((plan / "uav1.waypoints").read_text())[:-2]
            v.load_mission([WireItem(seq=i.seq, frame=i.frame, command=i.command, param1=i.param1,
                                     param2=i.param2, param3=i.param3, param4=i.param4, x=i.x, y=i.y,
                                     z=i.z) for i in items])
            assert v.mission_rejection == "Mission rejected: Landing waypoint/pattern required."
        t0 = time.monotonic()
        rep = start_fleet(plan, fleet.endpoints, duration_s=600.0, out=out)
        took = time.monotonic() - t0
    assert took < 40.0                                    # not 600 s of "ERROR": it stopped
    for s in rep.statuses:
        assert "MAV_CMD_MISSION_START failed: COMMAND_ACK MAV_RESULT_DENIED (2)" in s.error
        assert '"Mission start denied! No valid mission"' in s.error
    said = [ln for ln in out.getvalue().splitlines() if "MISSION_START failed" in ln]
    assert sorted(ln.split(" ")[0] for ln in said) == ["uav1", "uav2"]   # once per vehicle
