"""A vehicle that does not stand where the plan's crew brief launches it, or faces another
heading, is refused before anything is sent: ArduPlane climbs out on the heading it faces."""

from __future__ import annotations

import json
import re

import pytest

from convoy_mav.cli import main
from convoy_mav.control.fleet import start_fleet
from convoy_mav.geo import enu2geodetic
from convoy_mav.link.errors import PrecheckError
from convoy_mav.link.launch_check import heading_error_deg, stand_problems
from convoy_mav.link.upload import upload_fleet
from convoy_mav.sim.fleet import Fleet

SCENARIO = """
name = "two"
[convoy]
lat_deg = -35.3524466
lon_deg = 149.1751376
ground_alt_m = 584.0
[launch]
lat_deg = -35.363262
lon_deg = 149.165237
alt_amsl_m = 584.0
heading_deg = 30.0
interval_s = 40.0
[sensor]
radius_m = 150.0
[aircraft]
count = 2
autopilot = "ardupilot"
airspeed_mps = 22.0
max_bank_deg = 35.0
altitude_m = 100.0
"""


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("stand")
    (root / "two.toml").write_text(SCENARIO)
    assert main(["plan", str(root / "two.toml"), "--out", str(root / "plan")]) == 0
    return root / "plan"


def test_plan_states_the_crew_brief(plan_dir, capsys):
    doc = json.loads((plan_dir / "plan.json").read_text())
    crew = doc["crew"]
    assert crew["heading_deg"] == 30.0 and crew["heading_from"] == "launch.heading_deg"
    assert crew["interval_s"] == 40.0 and crew["order"] == ["uav1", "uav2"]
    assert [r["launch_s"] for r in crew["launch"]] == [0.0, 40.0]
    assert [a["launch_s"] for a in doc["aircraft"]] == [0.0, 40.0]
    # the schedule starts each at its launch slot, and a crew-launched plan is released from its holds
    assert [r["start_s"] for r in doc["schedule"]] == [0.0, 40.0]
    assert doc["missions"]["timing"] == "release"
    # the later aircraft's hold absorbs its later launch: it still joins its slot
    for ac in doc["aircraft"]:
        ev = {e["name"]: e["t_s"] for e in ac["timeline"]["events"]}
        assert ev["start"] == ac["launch_s"] and ev["staging_arrive"] < ev["staging_exit"] < ev["join"]


def test_pure_check_names_heading_and_distance():
    doc = {"crew": {"heading_deg": 30.0, "heading_tolerance_deg": 10.0, "position_tolerance_m": 25.0,
                    "launch": [{"name": "uav1", "lat_deg": -35.363262, "lon_deg": 149.165237}]}}
    assert heading_error_deg(355.0, 5.0) == pytest.approx(10.0)
    assert stand_problems(doc, "uav1", 1, home=(-35.363262, 149.165237), heading_deg=37.0) == []
    lat, lon, _ = enu2geodetic(0.0, 200.0, 0.0, -35.363262, 149.165237, 0.0)
    p = stand_problems(doc, "uav1", 1, home=(lat, lon), heading_deg=120.0)
    assert len(p) == 2
    assert re.search(r"uav1 \(sysid 1\): stands 200 m from its planned launch point", p[0])
    assert re.search(r"faces 120 deg, the plan launches it on 30 deg \(90 deg off", p[1])
    assert all("convoy-mav plan SCENARIO --connect" in x for x in p)
    assert stand_problems({}, "uav1", 1, home=(lat, lon), heading_deg=120.0) == []   # no crew brief


@pytest.mark.timeout(120)
def test_start_refuses_a_vehicle_facing_another_heading(plan_dir, capsys):
    # uav2 lined up 90 deg off the runway heading: refused, one line naming it; nothing is started
    with Fleet(count=2, autopilot="ardupilot", speedup=10.0, home=(-35.363262, 149.165237, 584.0),
               headings_deg=[30.0, 120.0]) as fleet:
        # written without the stand check (upload makes the same one: the last test), then start
        assert upload_fleet(plan_dir, fleet.endpoints, progress=False, home_max_distance_m=0).ok
        with pytest.raises(PrecheckError) as exc:
            start_fleet(plan_dir, fleet.endpoints, duration_s=5.0)
        assert [r for r in exc.value.reasons if "uav2 (sysid 2): faces 120 deg" in r]
        assert not [r for r in exc.value.reasons if r.startswith("uav1")]
        argv = ["start", str(plan_dir), *sum((["--connect", e] for e in fleet.endpoints), []), "--duration", "5"]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "uav2 (sysid 2): faces 120 deg, the plan launches it on 30 deg" in err
        for v in fleet.vehicles:
            assert v.call(lambda x: x.aircraft.armed) is False


@pytest.mark.timeout(120)
def test_start_refuses_a_vehicle_standing_away_from_its_launch_point(plan_dir):
    lat, lon, _ = enu2geodetic(200.0, 0.0, 0.0, -35.363262, 149.165237, 0.0)
    with Fleet(count=2, autopilot="ardupilot", speedup=10.0, home=(lat, lon, 584.0),
               headings_deg=[30.0, 30.0]) as fleet:
        with pytest.raises(PrecheckError) as exc:
            start_fleet(plan_dir, fleet.endpoints, duration_s=5.0)
        reasons = exc.value.reasons
        assert len(reasons) == 2 and all(re.search(r"stands 200 m from its planned launch point", r)
                                         for r in reasons), reasons


@pytest.mark.timeout(180)
def test_plan_connect_plans_for_where_the_vehicles_stand_and_face(tmp_path, capsys):
    # the crew stands both aircraft 300 m east of the scenario's launch point, facing 75 deg
    lat, lon, _ = enu2geodetic(300.0, 0.0, 0.0, -35.363262, 149.165237, 0.0)
    (tmp_path / "two.toml").write_text(SCENARIO)
    with Fleet(count=2, autopilot="ardupilot", speedup=10.0, home=(lat, lon, 590.0),
               headings_deg=[75.0, 77.0]) as fleet:
        conn = sum((["--connect", e] for e in fleet.endpoints), [])
        assert main(["plan", str(tmp_path / "two.toml"), *conn, "--out", str(tmp_path / "p")]) == 0
        err = capsys.readouterr().err
        assert "from the vehicles: launch" in err and "heading 76 deg" in err
        doc = json.loads((tmp_path / "p" / "plan.json").read_text())
        assert doc["crew"]["heading_deg"] == 76.0
        assert doc["launch_lat_deg"] == pytest.approx(lat, abs=1e-6)
        assert doc["launch_alt_amsl_m"] == pytest.approx(590.0, abs=0.5)
        # the plan now agrees with the vehicles: start's stand check passes them
        from convoy_mav.control.fleet import _stand_problems
        from convoy_mav.control.schedule import timing_from_plan
        from convoy_mav.link.connection import GroundStation
        with GroundStation(fleet.endpoints) as gs:
            found = gs.require([1, 2], timeout_s=10.0)
            assert _stand_problems(doc, timing_from_plan(doc, {"uav1": 1, "uav2": 2}), found) == []


@pytest.mark.timeout(120)
def test_plan_connect_refuses_vehicles_lined_up_on_two_headings(tmp_path, capsys):
    (tmp_path / "two.toml").write_text(SCENARIO)
    with Fleet(count=2, autopilot="ardupilot", speedup=10.0, home=(-35.363262, 149.165237, 584.0),
               headings_deg=[0.0, 90.0]) as fleet:
        conn = sum((["--connect", e] for e in fleet.endpoints), [])
        assert main(["plan", str(tmp_path / "two.toml"), *conn, "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err
    assert "the vehicles do not stand as one crew launches them" in err
    assert re.search(r"uav1 \(sysid 1\): faces 0 deg, the others 45 deg", err)
    assert re.search(r"uav2 \(sysid 2\): faces 90 deg, the others 45 deg", err)
    assert not (tmp_path / "p").exists()


@pytest.mark.timeout(120)
def test_upload_refuses_a_vehicle_facing_another_heading_and_writes_nothing(plan_dir, capsys):
    with Fleet(count=2, autopilot="ardupilot", speedup=10.0, home=(-35.363262, 149.165237, 584.0),
               headings_deg=[30.0, 300.0]) as fleet:
        before = [list(v.mission) for v in fleet.vehicles]
        argv = ["upload", str(plan_dir), *sum((["--connect", e] for e in fleet.endpoints), [])]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "uav2 (sysid 2): faces 300 deg, the plan launches it on 30 deg (90 deg off" in err
        assert "uav1 (sysid 1)" not in err
        assert [list(v.mission) for v in fleet.vehicles] == before       # nothing written to either


@pytest.mark.timeout(120)
def test_upload_refuses_arduplanes_that_would_refuse_to_arm_the_landing(plan_dir, capsys):
    # ArduPlane's RTL_AUTOLAND 0 (its default) refuses to arm a mission holding a DO_LAND_START
    with Fleet(count=2, autopilot="ardupilot", speedup=10.0, home=(-35.363262, 149.165237, 584.0),
               headings_deg=[30.0, 30.0], params={"RTL_AUTOLAND": 0.0}) as fleet:
        argv = ["upload", str(plan_dir), *sum((["--connect", e] for e in fleet.endpoints), [])]
        assert main(argv) == 2
        err = capsys.readouterr().err
        for n in (1, 2):
            assert f"uav{n} (sysid {n}): RTL_AUTOLAND is 0 on the vehicle" in err
        assert all(not v.mission or len(v.mission) <= 1 for v in fleet.vehicles)
