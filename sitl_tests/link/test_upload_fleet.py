"""`convoy-mav upload` end to end over loopback UDP against the project's fake vehicles."""

from __future__ import annotations

import re
import threading
import time

import pytest
from pymavlink import mavwp

from convoy_mav.cli import main
from convoy_mav.link.errors import PrecheckError, SigningError
from convoy_mav.link.protocol import same_mission
from convoy_mav.link.upload import upload_fleet
from convoy_mav.sim.fleet import Fleet
from link_peers import held, make_plan_dir, mission_items, preload

NAMES5 = [(f"uav{i}", i) for i in range(1, 6)]


def plan_items(plan_dir, name):
    from convoy_mav.formats import waypoints
    return waypoints.loads((plan_dir / f"{name}.waypoints").read_text())


@pytest.mark.timeout(60)
def test_five_vehicles_in_parallel_verified_with_backups(tmp_path, capsys):
    plan = make_plan_dir(tmp_path / "plan", NAMES5, "ardupilot")
    old = mission_items("ardupilot", 6, tag=40)
    with Fleet(count=5, autopilot="ardupilot") as fleet:
        for v in fleet.vehicles:
            preload(v, old)
        rc = main(["upload", str(plan), *sum((["--connect", e] for e in fleet.endpoints), [])])
        out = capsys.readouterr().out
        assert rc == 0, out
        for v in fleet.vehicles:
            name = f"uav{v.sysid}"
            assert same_mission(plan_items(plan, name), held(v), "ardupilot") is None
        assert out.count("verified") == 5
    backups = sorted((plan / "backups").glob("*.waypoints"))
    assert [b.name.split("-")[0] for b in backups] == [f"uav{i}" for i in range(1, 6)]
    # each backup is the old mission, as a third-party reader (pymavlink's mavwp) sees it
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(backups[2])) == 6
    assert round(loader.wp(5).param3) == -190


@pytest.mark.timeout(60)
def test_one_shared_link_five_sysids(tmp_path):
    plan = make_plan_dir(tmp_path / "plan", NAMES5, "px4")
    with Fleet(count=5, autopilot="px4", shared_port=True) as fleet:
        assert len(set(fleet.endpoints)) == 1
        rep = upload_fleet(plan, fleet.endpoints[:1], progress=False)
        assert rep.ok, rep.table()
        for v in fleet.vehicles:
            # each sysid got its own mission, not a neighbour's (loiter radius differs per aircraft)
            assert same_mission(plan_items(plan, f"uav{v.sysid}"), held(v), "px4") is None


@pytest.mark.timeout(120)
def test_lossy_link_30pct_with_duplicates_and_reordering_still_verified(tmp_path):
    plan = make_plan_dir(tmp_path / "plan", NAMES5, "ardupilot")
    with Fleet(count=5, autopilot="ardupilot", loss=0.3, duplicate=0.1, reorder=0.1, seed=7) as fleet:
        rep = upload_fleet(plan, fleet.endpoints, progress=False, discover_timeout_s=15)
        assert rep.ok, rep.table()
        for v in fleet.vehicles:
            assert same_mission(plan_items(plan, f"uav{v.sysid}"), held(v), "ardupilot") is None


@pytest.mark.timeout(90)
def test_vehicle_dropping_mid_upload_is_restored_never_a_mix(tmp_path):
    plan = make_plan_dir(tmp_path / "plan", [("uav1", 1), ("uav2", 2)], "ardupilot", n_items=40)
    old = mission_items("ardupilot", 30, tag=70)
    with Fleet(count=2, autopilot="ardupilot", latency_s=0.01) as fleet:
        for v in fleet.vehicles:
            preload(v, old)
        victim = fleet.vehicles[0]
        new1 = plan_items(plan, "uav1")
        dropped = threading.Event()

        def saboteur():
            # drop the link once the vehicle has started overwriting its mission with new items
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and not dropped.is_set():
                m = victim.mission
                started = len(m) > 3 and m[3].x == new1[3].x
                complete = len(m) == len(new1) and m[-1].param3 == new1[-1].param3
                if started and not complete:
                    victim.drop_link(7.0)
                    dropped.set()
                time.sleep(0.002)

        th = threading.Thread(target=saboteur, daemon=True)
        th.start()
        rep = upload_fleet(plan, fleet.endpoints, progress=False, attempts=1)
        th.join(timeout=5)
        assert dropped.is_set(), "the test never caught the upload in progress"
        o1, o2 = rep.outcomes
        assert o2.status == "verified"
        now = held(victim)
        assert o1.status == "failed"
        assert "timed out" in o1.reason and "sysid 1" in o1.reason
        assert "previous mission" in o1.holds and "restored" in o1.holds
        assert same_mission(old, now, "ardupilot") is None        # the old one, not a mix


@pytest.mark.timeout(30)
def test_wrong_signing_key_is_refused(tmp_path, capsys):
    plan = make_plan_dir(tmp_path / "plan", [("uav1", 1)], "ardupilot")
    with Fleet(count=1, autopilot="ardupilot", signing_key="right horse battery") as fleet:
        before = held(fleet.vehicles[0])
        with pytest.raises(SigningError, match="signature"):
            upload_fleet(plan, fleet.endpoints, signing_key=b"\x01" * 32, progress=False, discover_timeout_s=3)
        with pytest.raises(SigningError, match="signs its MAVLink 2 packets"):
            upload_fleet(plan, fleet.endpoints, progress=False, discover_timeout_s=3)
        assert held(fleet.vehicles[0]) == before
        # and the right passphrase works, through the CLI
        rc = main(["upload", str(plan), "--connect", fleet.endpoints[0], "--signing-key", "right horse battery"])
        assert rc == 0, capsys.readouterr()
        assert same_mission(plan_items(plan, "uav1"), held(fleet.vehicles[0]), "ardupilot") is None


@pytest.mark.timeout(30)
def test_dialect_mismatch_refused_before_anything_is_sent(tmp_path, capsys):
    plan = make_plan_dir(tmp_path / "plan", [("uav1", 1), ("uav2", 2)], "ardupilot")
    old = mission_items("px4", 5, tag=11)
    with Fleet(count=2, autopilot="px4") as fleet:
        for v in fleet.vehicles:
            preload(v, old)
        rc = main(["upload", str(plan), *sum((["--connect", e] for e in fleet.endpoints), [])])
        err = capsys.readouterr().err
        assert rc == 2
        assert "uav1 (sysid 1): HEARTBEAT autopilot is px4 (12), the mission is written for ardupilot (3)" in err
        assert "uav2 (sysid 2)" in err and "nothing was sent" in err
        # a headline, then one line per reason (one per vehicle), nothing else
        lines = err.strip().splitlines()
        assert len(lines) == 3, lines
        assert "nothing was sent (2 reasons)" in lines[0]
        assert lines[1].strip().startswith("uav1 (sysid 1): HEARTBEAT autopilot is px4 (12)")
        assert lines[2].strip().startswith("uav2 (sysid 2): HEARTBEAT autopilot is px4 (12)")
        for v in fleet.vehicles:
            assert same_mission(old, held(v), "px4") is None
    assert not (plan / "backups").exists()


@pytest.mark.timeout(30)
def test_home_far_from_launch_refused(tmp_path):
    plan = make_plan_dir(tmp_path / "plan", [("uav1", 1)], "ardupilot", launch=(-35.40, 149.165237))
    with Fleet(count=1, autopilot="ardupilot") as fleet:
        with pytest.raises(PrecheckError, match=r"uav1 \(sysid 1\): home -35.363262,149.165237 is 4\d{3} m"):
            upload_fleet(plan, fleet.endpoints, progress=False)
        rep = upload_fleet(plan, fleet.endpoints, progress=False, home_max_distance_m=6000)
        assert rep.ok


@pytest.mark.timeout(40)
def test_dry_run_sends_nothing_and_rerun_is_safe(tmp_path, capsys):
    plan = make_plan_dir(tmp_path / "plan", [("uav1", None), ("uav2", None)], "px4")
    with Fleet(count=2, autopilot="px4", sysid_base=11) as fleet:
        args = ["upload", str(plan), *sum((["--connect", e] for e in fleet.endpoints), []), "--map", "uav1=12,uav2=11"]
        assert main(args + ["--dry-run"]) == 0
        out = capsys.readouterr().out
        assert re.search(r"uav1\s+12\s+would-send", out) and re.search(r"uav2\s+11\s+would-send", out)
        assert all(v.mission == [] for v in fleet.vehicles)
        assert main(args) == 0
        assert same_mission(plan_items(plan, "uav1"), held(fleet.vehicles[1]), "px4") is None
        assert same_mission(plan_items(plan, "uav2"), held(fleet.vehicles[0]), "px4") is None
        capsys.readouterr()
        assert main(args) == 0                 # again: nothing to change, still verified
        assert "already on board" in capsys.readouterr().out
        # no sysids in the plan and no --map: discovered in ascending order
        rep = upload_fleet(plan, fleet.endpoints, progress=False)
        assert [(o.name, o.sysid) for o in rep.outcomes] == [("uav1", 11), ("uav2", 12)]


def test_bad_connection_string_is_one_line_error(tmp_path, capsys):
    plan = make_plan_dir(tmp_path / "plan", [("uav1", 1)], "px4")
    assert main(["upload", str(plan), "--connect", "udp-out:127.0.0.1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("convoy-mav upload: error: --connect 'udp-out:127.0.0.1': not a connection string")
    assert main(["upload", str(plan), "--connect", "udpout:127.0.0.1:9", "--backend", "mavsdk",
                 "--signing-key", "x"]) == 2
    assert "MAVSDK has no MAVLink 2 signing" in capsys.readouterr().err
    assert main(["upload", str(plan), "--connect", "udpout:127.0.0.1:9", "--map", "uav1=x"]) == 2
    assert "--map 'uav1=x': expected NAME=SYSID" in capsys.readouterr().err


@pytest.mark.timeout(90)
def test_mavsdk_backend_keeps_libmavsdk_debug_out_of_the_terminal(tmp_path):
    """libmavsdk prints its own debug lines on stdout unless its log is taken over; a user of
    `upload --backend mavsdk` sees our table, not MAVSDK's chatter."""
    import subprocess
    import sys

    plan = make_plan_dir(tmp_path / "plan", [("uav1", 1), ("uav2", 2)], "px4")
    with Fleet(count=2, autopilot="px4") as fleet:
        p = subprocess.run([sys.executable, "-m", "convoy_mav", "upload", str(plan), "--backend", "mavsdk",
                            *sum((["--connect", e] for e in fleet.endpoints), [])],
                           capture_output=True, text=True, timeout=80)
    assert p.returncode == 0, p.stdout + p.stderr
    assert p.stdout.count("verified") == 2
    assert "Debug" not in p.stdout + p.stderr and "mavsdk_impl.cpp" not in p.stdout + p.stderr
