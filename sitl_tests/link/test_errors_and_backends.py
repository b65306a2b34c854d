"""MISSION_ACK codes become typed errors carrying the code, the same from both backends; the
MAVSDK backend runs the whole upload; signing keys match MAVProxy's."""

from __future__ import annotations

import pytest

from convoy_mav.link.backends import MavsdkBackend, PymavlinkBackend
from convoy_mav.link.errors import MissionAckError
from convoy_mav.link.protocol import same_mission
from convoy_mav.link.signing import parse_signing_key
from convoy_mav.link.upload import upload_fleet
from convoy_mav.missions.items import MissionItem
from convoy_mav.sim.fleet import Fleet
from link_peers import held, make_plan_dir, mission_items, preload


def with_loiter_turns(items):
    """PX4 has no LOITER_TURNS: its upload is refused with MAV_MISSION_UNSUPPORTED."""
    bad = list(items)
    bad[3] = MissionItem(seq=3, command=18, param1=2, param3=100, x=items[3].x, y=items[3].y, z=90.0)
    return bad


@pytest.mark.timeout(40)
@pytest.mark.parametrize("backend", [PymavlinkBackend, MavsdkBackend])
def test_ack_code_is_a_typed_error_from_both_backends(backend):
    good, bad = mission_items("px4", 8), with_loiter_turns(mission_items("px4", 8, tag=5))
    with Fleet(count=1, autopilot="px4") as fleet:
        with backend(fleet.endpoints) as be:
            v = be.vehicles([1], timeout_s=10)[1]
            v.upload(good)
            with pytest.raises(MissionAckError) as ei:
                v.upload(bad)
            assert ei.value.code == 3 and ei.value.sysid == 1
            assert "MISSION_ACK MAV_MISSION_UNSUPPORTED (3)" in str(ei.value)
            assert "\n" not in str(ei.value)
            # PX4 writes atomically: the refused upload left the old mission in place
            assert same_mission(good, v.download(), "px4") is None


@pytest.mark.timeout(40)
def test_refused_ardupilot_upload_is_restored_without_retrying(tmp_path, capsys):
    plan = make_plan_dir(tmp_path / "plan", [("uav1", 1)], "ardupilot", n_items=8)
    from convoy_mav.formats import waypoints
    items = waypoints.loads((plan / "uav1.waypoints").read_text())
    items[5] = MissionItem(seq=5, command=16, frame=1, x=10, y=10, z=5.0)   # MAV_FRAME_LOCAL_NED
    (plan / "uav1.waypoints").write_text(waypoints.dumps(items))
    old = mission_items("ardupilot", 12, tag=9)
    with Fleet(count=1, autopilot="ardupilot") as fleet:
        preload(fleet.vehicles[0], old)
        rep = upload_fleet(plan, fleet.endpoints, progress=False)
        o = rep.outcomes[0]
        assert o.status == "failed" and o.attempts == 1          # a refusal is not retried
        assert "MAV_MISSION_UNSUPPORTED_FRAME (2)" in o.reason
        assert "restored" in o.holds                              # ArduPilot had started overwriting
        assert same_mission(old, held(fleet.vehicles[0]), "ardupilot") is None
        # the command: non-zero, one line naming the vehicle, why, and what it now holds
        from convoy_mav.cli import main
        assert main(["upload", str(plan), "--connect", fleet.endpoints[0]]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("convoy-mav upload: error: uav1 (sysid 1) failed: ")
        assert "MAV_MISSION_UNSUPPORTED_FRAME" in err[0] and "it now holds its previous mission (12 items)" in err[0]


@pytest.mark.timeout(60)
def test_mavsdk_backend_uploads_a_fleet_verified(tmp_path, capsys):
    from convoy_mav.cli import main
    plan = make_plan_dir(tmp_path / "plan", [(f"uav{i}", i) for i in range(1, 4)], "ardupilot")
    with Fleet(count=3, autopilot="ardupilot") as fleet:
        rc = main(["upload", str(plan), "--backend", "mavsdk",
                   *sum((["--connect", e] for e in fleet.endpoints), [])])
        assert rc == 0, capsys.readouterr()
        from convoy_mav.formats import waypoints
        for v in fleet.vehicles:
            want = waypoints.loads((plan / f"uav{v.sysid}.waypoints").read_text())
            assert same_mission(want, held(v), "ardupilot") is None
    assert len(list((plan / "backups").glob("*.waypoints"))) == 3


def test_signing_key_matches_mavproxy():
    from MAVProxy.modules.mavproxy_signing import SigningModule
    assert parse_signing_key("correct horse") == SigningModule.passphrase_to_key(None, "correct horse")
    hexkey = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff"
    assert parse_signing_key(hexkey) == bytes.fromhex(hexkey)
    assert len(parse_signing_key("x")) == 32


def test_bench_prints_a_table(capsys):
    from convoy_mav.link import bench
    assert bench.main(["--counts", "1", "--losses", "0", "--backends", "pymavlink", "--items", "5"]) == 0
    out = capsys.readouterr().out
    assert "floor 2(n+1) x RTT" in out and "pymavlink" in out and "1/1" in out
