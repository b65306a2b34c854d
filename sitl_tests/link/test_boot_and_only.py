"""Upload right after power-on (fake vehicles booting like ArduPlane: no fix, no home, pre-arm
refusing arming, NO_SPACE for a moment) and re-uploading only some aircraft (`--only`)."""

from __future__ import annotations

import io
import re
import subprocess
import sys
import time

import pytest

from convoy_mav.cli import main
from convoy_mav.link.connection import Link
from convoy_mav.link.errors import MissionAckError, PrecheckError
from convoy_mav.link.protocol import MissionClient, same_mission
from convoy_mav.link.upload import upload_fleet
from convoy_mav.sim.fleet import Fleet
from link_peers import held, make_plan_dir, mission_items, preload
from sitl_net import free_udp_port

CLI = [sys.executable, "-m", "convoy_mav"]


def plan_items_of(plan_dir, name):
    from convoy_mav.formats import waypoints
    return waypoints.loads((plan_dir / f"{name}.waypoints").read_text())


def _connects(endpoints):
    return sum((["--connect", e] for e in endpoints), [])


@pytest.mark.timeout(60)
def test_upload_waits_for_home_of_vehicles_just_powered_on(tmp_path, capsys):
    """`convoy-mav sim --boot-s` vehicles have no GPS fix and no home for a while; `upload`
    waits, one status line per vehicle, then verifies."""
    plan = make_plan_dir(tmp_path / "plan", [("uav1", 1), ("uav2", 2)], "ardupilot")
    port = free_udp_port()
    sim = subprocess.Popen(CLI + ["sim", "--vehicles", "2", "--port", str(port), "--boot-s", "6"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert "booting for 6 s" in sim.stdout.readline()
        eps = [f"udpout:127.0.0.1:{port + i}" for i in range(2)]
        t0 = time.monotonic()
        rc = main(["upload", str(plan), *_connects(eps), "--home-timeout", "30"])
        took = time.monotonic() - t0
        out = capsys.readouterr().out
        assert rc == 0, out
        for name in ("uav1", "uav2"):
            waits = [ln for ln in out.splitlines() if ln.startswith(f"{name}: waiting")]
            assert waits == [f"{name}: waiting for a home position (no GPS fix yet); up to 30 s (--home-timeout)"]
            assert re.search(rf"^{name}: home position received after \d+\.\d s$", out, re.M)
            assert re.search(rf"^{name}\s+\d\s+verified", out, re.M)
        assert took > 3.0          # it really waited for the boot (6 s from the sim's start)
    finally:
        sim.terminate()
        sim.communicate(timeout=10)


@pytest.mark.timeout(60)
def test_booting_vehicle_refuses_arming_and_home_until_fixed(tmp_path):
    with Fleet(count=1, autopilot="ardupilot", boot_s=3.0) as fleet, Link(fleet.endpoints[0]) as link:
        link.wait_vehicles(sysids=[1], timeout_s=5)
        c = MissionClient(link, 1)
        assert c.request_message("HOME_POSITION", 242, timeout_s=1.0) is None
        with link.subscribe(1, 1, ("STATUSTEXT",)) as texts:
            with pytest.raises(Exception, match=r"FAILED \(4\)"):
                c.command(400, (1,), "arm", retries=0)
            t = texts.get(2.0)
            assert t is not None and "PreArm" in t.text
        gps = c.request_message("GPS_RAW_INT", 24, timeout_s=1.0)
        assert gps is not None and gps.fix_type < 3
        time.sleep(3.5)
        h = c.request_message("HOME_POSITION", 242, timeout_s=2.0)
        assert h is not None and h.latitude == pytest.approx(-353632620, abs=1)
        assert c.request_message("GPS_RAW_INT", 24, timeout_s=1.0).fix_type >= 3
        assert fleet.vehicles[0].aircraft.armed is False


@pytest.mark.timeout(60)
def test_home_timeout_fails_with_one_clear_line_and_nothing_written(tmp_path, capsys):
    plan = make_plan_dir(tmp_path / "plan", [("uav1", 1)], "ardupilot")
    old = mission_items("ardupilot", 5, tag=30)
    with Fleet(count=1, autopilot="ardupilot", boot_s=1e4) as fleet:
        preload(fleet.vehicles[0], old)
        t0 = time.monotonic()
        rc = main(["upload", str(plan), *_connects(fleet.endpoints), "--home-timeout", "5"])
        took = time.monotonic() - t0
        cap = capsys.readouterr()
        assert rc == 2
        assert 5.0 <= took < 15.0
        assert cap.out.count("uav1: waiting for a home position (no GPS fix yet)") == 1
        err = cap.err.strip().splitlines()
        assert len(err) == 1
        assert "uav1 (sysid 1): no HOME_POSITION within 5 s (no GPS fix yet" in err[0]
        assert "nothing was sent" in err[0]
        assert same_mission(old, held(fleet.vehicles[0]), "ardupilot") is None
    assert not (plan / "backups").exists()


@pytest.mark.timeout(60)
def test_no_space_right_after_boot_is_retried_not_a_failure(tmp_path):
    plan = make_plan_dir(tmp_path / "plan", [("uav1", 1)], "ardupilot")
    with Fleet(count=1, autopilot="ardupilot", boot_s=16.0) as fleet:   # NO_SPACE for its first 4 s
        with Link(fleet.endpoints[0]) as link:
            link.wait_vehicles(sysids=[1], timeout_s=5)
            with pytest.raises(MissionAckError) as exc:
                MissionClient(link, 1).upload(mission_items("ardupilot", 5))
            assert exc.value.code == 4                      # the vehicle really says NO_SPACE now
        rep = upload_fleet(plan, fleet.endpoints, progress=False, home_max_distance_m=0,
                           home_timeout_s=20, out=io.StringIO())
        (o,) = rep.outcomes
        assert o.status == "verified", rep.table()
        assert o.attempts == 1                               # the retries used up no attempt
        assert same_mission(plan_items_of(plan, "uav1"), held(fleet.vehicles[0]), "ardupilot") is None


@pytest.mark.timeout(60)
def test_no_space_from_a_vehicle_up_for_long_fails_at_once(tmp_path):
    """A mission bigger than the vehicle holds is not a boot moment: no waiting."""
    plan = make_plan_dir(tmp_path / "plan", [("uav1", 1)], "ardupilot", n_items=10)
    with Fleet(count=1, autopilot="ardupilot", speedup=200, params={"MIS_TOTAL": 6}) as fleet:
        time.sleep(0.6)                                      # > 60 s of vehicle time since boot
        t0 = time.monotonic()
        rep = upload_fleet(plan, fleet.endpoints, progress=False, home_timeout_s=30, out=io.StringIO())
        assert time.monotonic() - t0 < 8
        (o,) = rep.outcomes
        assert o.status == "failed" and "MAV_MISSION_NO_SPACE" in o.reason


@pytest.mark.timeout(60)
def test_only_some_aircraft_others_untouched_and_not_required(tmp_path, capsys):
    names = [(f"uav{i}", i) for i in range(1, 6)]
    plan = make_plan_dir(tmp_path / "plan", names, "ardupilot")
    old = mission_items("ardupilot", 6, tag=50)
    with Fleet(count=3, autopilot="ardupilot") as fleet:      # sysids 1..3 on line, 4 and 5 not
        for v in fleet.vehicles:
            preload(v, old)
        args = ["upload", str(plan), *_connects(fleet.endpoints), "--only", "uav3,uav2"]
        assert main(args + ["--dry-run"]) == 0
        out = capsys.readouterr().out
        assert re.search(r"^uav2\s+2\s+would-send", out, re.M) and re.search(r"^uav3\s+3\s+would-send", out, re.M)
        for name in ("uav1", "uav4", "uav5"):
            assert re.search(rf"^{name}\s+\d\s+skipped\s.*not contacted", out, re.M)
        assert "--only: uav2, uav3 (2 of 5 aircraft)" in out
        assert all(same_mission(old, held(v), "ardupilot") is None for v in fleet.vehicles)

        assert main(args) == 0
        out = capsys.readouterr().out
        assert re.search(r"^uav2\s+2\s+verified", out, re.M) and re.search(r"^uav3\s+3\s+verified", out, re.M)
        assert same_mission(old, held(fleet.vehicles[0]), "ardupilot") is None     # uav1 untouched
        for v in fleet.vehicles[1:]:
            assert same_mission(plan_items_of(plan, f"uav{v.sysid}"), held(v), "ardupilot") is None
    backups = sorted(p.name.split("-")[0] for p in (plan / "backups").glob("*.waypoints"))
    assert backups == ["uav2", "uav3"]


def test_only_names_checked_against_the_plan(tmp_path, capsys):
    plan = make_plan_dir(tmp_path / "plan", [("uav1", 1), ("uav2", None)], "px4")
    assert main(["upload", str(plan), "--dry-run", "--only", "uav9,uav1"]) == 2
    assert capsys.readouterr().err.strip() == ("convoy-mav upload: error: --only uav9: not in the plan "
                                               "(aircraft: uav1, uav2)")
    with pytest.raises(PrecheckError, match=r"--only: no sysid for uav2 .* give --map"):
        upload_fleet(plan, [], dry_run=True, only=["uav2"])
    rep = upload_fleet(plan, [], dry_run=True, only=["uav2"], sysid_map={"uav2": 7})
    assert [(o.name, o.sysid, o.status) for o in rep.outcomes] == [("uav1", 1, "skipped"), ("uav2", 7, "would-send")]
