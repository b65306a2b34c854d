"""`upload` to an aircraft that is flying (CI; fake PX4 set up as PX4's SITL behaves,
sitl_tests/data/px4/inflight.json): the plan files mark the take-off current, and an airborne PX4
given such a mission flies it again from its first leg. So `upload` refuses an armed vehicle,
one line, nothing written; `--in-flight` writes it with no item marked current, which PX4 (its
SITL: probe upload_none_current) takes without leaving the item it is flying."""

from __future__ import annotations

import threading
import time

import pytest

from record_inflight import small_plan_dir

from convoy_mav.cli import main
from convoy_mav.link.connection import GroundStation
from convoy_mav.link.protocol import MissionClient, Timeouts
from convoy_mav.sim.fleet import Fleet


@pytest.mark.timeout(90)
def test_upload_refuses_a_flying_px4_and_in_flight_keeps_its_loiter(tmp_path, capsys):
    # flying one plan; the plan to upload differs only in its loiter radius (20 % wider), as a
    # re-plan would (PX4 ignores an upload identical to what it holds)
    for sub in ("flying", "new"):
        (tmp_path / sub).mkdir()
    doc, seq, items = small_plan_dir(tmp_path / "flying" / "plan", factor=1.0)
    plan_dir = tmp_path / "new" / "plan"
    _doc, _seq, new_items = small_plan_dir(plan_dir, factor=1.2)
    assert new_items[seq].param3 != items[seq].param3
    with Fleet(count=1, autopilot="px4", home=(doc["launch_lat_deg"], doc["launch_lon_deg"], 0.0),
               speedup=50.0) as fleet:
        fv = fleet.vehicles[0]
        with GroundStation(fleet.endpoints) as gs:
            link, info = gs.require([1], timeout_s=10.0)[1]
            c = MissionClient(link, 1, info.compid, Timeouts())
            c.upload(items)
            c.command(400, (1,), "arm")
            c.command(300, (0, 0), "MAV_CMD_MISSION_START")
            deadline = time.monotonic() + 30.0
            while fv.call(lambda v: v.aircraft.current_seq) != seq:
                assert time.monotonic() < deadline, "never reached its loiter"
                time.sleep(0.05)
        before = fv.call(lambda v: [w.param3 for w in v.mission])
        rc = main(["upload", str(plan_dir), "--connect", fleet.endpoints[0], "--home-timeout", "5"])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1, err
        assert "uav1 (sysid 1): armed" in err[0] and "--in-flight" in err[0] and "nothing was sent" in err[0]
        assert fv.call(lambda v: [w.param3 for w in v.mission]) == before      # nothing written
        # the item it flies, watched every 5 ms of wall time (50 of its ms) while it is written
        seen: set[int] = set()
        stop = threading.Event()

        def watch():
            while not stop.is_set():
                seen.add(fv.call(lambda v: v.aircraft.current_seq))
                time.sleep(0.005)

        w = threading.Thread(target=watch, daemon=True)
        w.start()
        try:
            rc = main(["upload", str(plan_dir), "--connect", fleet.endpoints[0], "--home-timeout", "5",
                       "--in-flight"])
            time.sleep(0.5)                                  # 25 s of its time after the upload
        finally:
            stop.set()
            w.join()
        assert rc == 0, capsys.readouterr()
        assert fv.call(lambda v: [w.param3 for w in v.mission]) == [it.param3 for it in new_items]
        # never sent back over its staging legs (marked as the plan files mark it, it went to item 2)
        assert seen == {seq}, seen
        assert fv.call(lambda v: (v.aircraft.armed, v.aircraft.airborne)) == (True, True)
