"""The upload soak (`python -m convoy_mav.link.soak`) as a small smoke run: its own fake fleets,
faults and read-backs, one printed table. The 1000-trial run itself is not a test (README)."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from convoy_mav.link.soak import judge, mission


@pytest.mark.timeout(240)
def test_soak_smoke_run_prints_its_table_and_meets_its_target():
    r = subprocess.run([sys.executable, "-m", "convoy_mav.link.soak", "--trials", "4", "--jobs", "1",
                        "--seed", "3", "--quiet"], capture_output=True, text=True, timeout=230)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "upload soak on fake vehicles, 4 trials, seed 3" in r.stdout
    total = re.search(r"^\| all\s+\|\s+4 \|(.*)\|$", r.stdout, re.M)
    assert total, r.stdout
    counts = [int(c) for c in total.group(1).split("|")]
    assert sum(counts) >= 4                      # one outcome per vehicle, at least one per trial
    assert "target 0 mixed, 0 misdelivered, 0 hangs: met" in r.stdout


def test_judge_tells_the_outcomes_apart():
    old, new, other = (mission("ardupilot", 6, tag) for tag in (1, 2, 3))
    mixed = new[:3] + old[3:]
    assert judge("ardupilot", "verified", "", new, old, new, [other]) == "verified"
    assert judge("ardupilot", "failed", "timed out", old, old, new, [other]) == "restored"
    assert judge("ardupilot", "failed", "timed out", mixed, old, new, [other]) == "mixed"
    assert judge("ardupilot", "verified", "", other, old, new, [other]) == "misdelivered"
    assert judge("ardupilot", "verified", "", old, old, new, [other]) == "misdelivered"   # report lies
    assert judge("ardupilot", "refused", "no HEARTBEAT", old, old, new, [other]) == "refused"
    assert judge("ardupilot", None, "", old, old, new, [other]) == "hang"


@pytest.mark.timeout(30)
def test_a_second_ground_station_with_its_own_sysid_gets_its_replies():
    """The soak reads back through a ground station of system id 254: the vehicle addresses
    its answers to 254, and the link must take them (it used to accept only 255)."""
    from convoy_mav.link.connection import Link
    from convoy_mav.link.protocol import MissionClient
    from convoy_mav.sim.fleet import Fleet

    items = mission("px4", 5, 7)
    with Fleet(count=1, autopilot="px4") as fleet, Link(fleet.endpoints[0], sysid=254) as link:
        assert link.wait_vehicles(sysids=[1], timeout_s=5)
        c = MissionClient(link, 1)
        c.upload(items)
        from convoy_mav.link.protocol import same_mission
        assert same_mission(items, c.download(), "px4") is None


@pytest.mark.timeout(200)
def test_soak_against_vehicles_the_user_runs():
    """`--connect`: the soak's relay between the ground side and a vehicle it did not start
    (here `convoy-mav sim` in its own process, as a user would run ArduPilot SITL)."""
    from sitl_net import free_udp_port

    port = free_udp_port()
    sim = subprocess.Popen([sys.executable, "-m", "convoy_mav", "sim", "--port", str(port), "--boot-s", "2"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert "fake ardupilot" in sim.stdout.readline()
        r = subprocess.run([sys.executable, "-m", "convoy_mav.link.soak", "--connect", f"udpout:127.0.0.1:{port}",
                            "--trials", "3", "--seed", "2"], capture_output=True, text=True, timeout=190)
        assert r.returncode == 0, r.stdout + r.stderr
        assert f"upload soak against 1 user-run vehicle(s) (udpout:127.0.0.1:{port}), 3 trials" in r.stdout
        total = re.search(r"^\| all\s+\|\s+3 \|(.*)\|$", r.stdout, re.M)
        assert total and sum(int(c) for c in total.group(1).split("|")) == 3
        assert "setup-failed" not in r.stdout
        assert "target 0 mixed, 0 misdelivered, 0 hangs: met" in r.stdout
    finally:
        sim.terminate()
        sim.communicate(timeout=10)
