"""Mission files read back by the third-party readers users load them with, item for item."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from pymavlink import mavwp

from convoy_mav.errors import FormatError
from convoy_mav.formats import geojson, kml, qgc_plan, waypoints
from convoy_mav.missions.items import MissionItem

from mission_fixtures import built, mavsdk_ground, plan_for

SCEN = ["default", "px4", "windy"]


def _exact(a: MissionItem, b: MissionItem) -> bool:
    return a.same_as(b, param_tol=0.0, z_tol_m=0.0, xy_tol=0) and a.current == b.current \
        and a.autocontinue == b.autocontinue


@pytest.mark.parametrize("name", SCEN)
@pytest.mark.parametrize("timing", ["mission", "release"])
def test_waypoints_round_trip_exact(name, timing):
    _plan, _fleet, missions, _ = built(name, timing)
    for items in missions.values():
        text = waypoints.dumps(items)
        back = waypoints.loads(text)
        assert len(back) == len(items)
        assert all(_exact(a, b) and a.frame == b.frame for a, b in zip(items, back))
        assert waypoints.dumps(back) == text


def test_waypoints_layout_is_mission_planners():
    plan, _f, missions, _ = built("default")
    lines = waypoints.dumps(missions["uav1"]).splitlines()
    assert lines[0] == "QGC WPL 110"
    home = lines[1].split("\t")
    assert len(home) == 12 and home[:4] == ["0", "1", "0", "16"]          # home line, frame 0
    assert float(home[8]) == pytest.approx(plan.launch_lat_deg, abs=1e-7)
    assert float(home[10]) == pytest.approx(plan.launch_alt_amsl_m)
    for ln in lines[2:]:
        f = ln.split("\t")
        assert len(f) == 12
        assert all(len(v.split(".")[1]) == 8 for v in f[4:10])          # params, lat, lon: 8 decimals
        assert len(f[10].split(".")[1]) == 6                              # alt: 6


@pytest.mark.parametrize("name", SCEN)
def test_pymavlink_loader_reads_every_item(name, tmp_path):
    _plan, _f, missions, _ = built(name)
    for aname, items in missions.items():
        path = tmp_path / f"{aname}.waypoints"
        path.write_text(waypoints.dumps(items))
        wp = mavwp.MAVWPLoader()
        assert wp.load(str(path)) == len(items)
        for k, it in enumerate(items):
            w = wp.wp(k)
            assert (w.seq, w.frame, w.command, w.current, w.autocontinue) == \
                (it.seq, it.frame, it.command, it.current, it.autocontinue)
            for a, b in zip((w.param1, w.param2, w.param3, w.param4), it.params):
                assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, abs=1e-6)
            assert round(w.x * 1e7) == it.x and round(w.y * 1e7) == it.y
            assert w.z == pytest.approx(it.z, abs=1e-6)


def test_waypoints_bad_input_named():
    with pytest.raises(FormatError, match="line 1: header"):
        waypoints.loads("QGC WPL 100\n")
    with pytest.raises(FormatError, match="line 2: 5 fields"):
        waypoints.loads("QGC WPL 110\n0\t1\t0\t16\t0\n")
    with pytest.raises(FormatError, match="line 2: .*integers"):
        waypoints.loads("QGC WPL 110\n" + "\t".join(["x"] + ["0"] * 11) + "\n")


@pytest.mark.parametrize("name", SCEN)
def test_qgc_plan_round_trip_and_schema(name):
    plan, _f, missions, _ = built(name)
    for ap in plan.aircraft:
        items = missions[ap.name]
        text = qgc_plan.dumps(items, autopilot=ap.autopilot,
                              home=(plan.launch_lat_deg, plan.launch_lon_deg, plan.launch_alt_amsl_m))
        doc = json.loads(text)
        # what QGroundControl's loaders require
        assert doc["fileType"] == "Plan" and doc["version"] == 1 and isinstance(doc["groundStation"], str)
        assert doc["geoFence"] == {"circles": [], "polygons": [], "version": 2}
        assert doc["rallyPoints"] == {"points": [], "version": 2}
        m = doc["mission"]
        assert m["version"] == 2 and m["vehicleType"] == 1
        assert m["firmwareType"] == {"ardupilot": 3, "px4": 12}[ap.autopilot]
        assert m["plannedHomePosition"] == pytest.approx([plan.launch_lat_deg, plan.launch_lon_deg,
                                                          plan.launch_alt_amsl_m], abs=1e-7)
        home_slot = 1 if ap.autopilot == "ardupilot" else 0
        assert len(m["items"]) == len(items) - home_slot
        for d in m["items"]:
            assert d["type"] == "SimpleItem" and len(d["params"]) == 7 and isinstance(d["autoContinue"], bool)
            keys = {"Altitude", "AltitudeMode", "AMSLAltAboveTerrain"} & set(d)
            assert keys in (set(), {"Altitude", "AltitudeMode", "AMSLAltAboveTerrain"})
        if ap.autopilot == "px4":
            assert any(v is None for d in m["items"] for v in d["params"])   # NaN written as null
        back = qgc_plan.loads(text)
        assert back.autopilot == ap.autopilot
        assert len(back.items) == len(items) and all(_exact(a, b) for a, b in zip(items, back.items))
        assert qgc_plan.dumps(back.items, autopilot=ap.autopilot,
                              home=(back.home_lat_deg, back.home_lon_deg, back.home_alt_amsl_m)) == text


def test_qgc_plan_bad_input_named():
    with pytest.raises(FormatError, match="fileType"):
        qgc_plan.loads('{"fileType": "Nope"}')
    with pytest.raises(FormatError, match="rallyPoints"):
        qgc_plan.loads('{"fileType": "Plan", "version": 1, "groundStation": "x", "mission": {}, "geoFence": {}}')
    with pytest.raises(FormatError, match="firmwareType"):
        qgc_plan.loads(json.dumps({"fileType": "Plan", "version": 1, "groundStation": "x", "geoFence": {},
                                   "rallyPoints": {}, "mission": {"version": 2, "firmwareType": 7,
                                                                  "plannedHomePosition": [0, 0, 0], "items": []}}))


@pytest.mark.timeout(60)
@pytest.mark.parametrize("name", ["default", "px4"])
def test_mavsdk_imports_every_plan_item_for_item(name, exported):
    """MAVSDK 4.x's own QGC importer (needs a System: a heartbeat-only vehicle on loopback whose
    heartbeat says ArduPilot or PX4, since the importer prepends the planned home for ArduPilot).
    The exported files hold the plan's own timing (write_plan_dir: ground release for a crew launch)."""
    from convoy_mav.missions.build import default_timing

    plan, _f, missions, _ = built(name, default_timing(plan_for(name)))
    ap_id = {"ardupilot": 3, "px4": 12}[plan.aircraft[0].autopilot]
    with mavsdk_ground(ap_id) as mr:
        for ap in plan.aircraft:
            data = mr.import_qgroundcontrol_mission_from_string((exported[name] / f"{ap.name}.plan").read_text())
            got = [MissionItem(seq=i.seq, frame=i.frame, command=i.command, current=i.current,
                               autocontinue=i.autocontinue, param1=i.param1, param2=i.param2,
                               param3=i.param3, param4=i.param4, x=i.x, y=i.y, z=i.z,
                               mission_type=i.mission_type) for i in data.mission_items]
            want = missions[ap.name]
            assert len(got) == len(want)
            for a, b in zip(got, want):
                # float32 params on the C side; frame 0 home comes back as 5 (same datum)
                assert a.same_as(b, param_tol=1e-4, z_tol_m=1e-3, xy_tol=0), (ap.name, a, b)
            assert sum(i.current for i in got) == 1
            # and its Mission Planner (.waypoints) importer
            mp = mr.import_mission_planner_mission_from_string(
                (exported[name] / f"{ap.name}.waypoints").read_text()).mission_items
            if ap.autopilot == "ardupilot":
                # for ArduPilot it prepends a copy of the home line (facts sheet 4c): skip it
                assert len(mp) == len(want) + 1
                mp = mp[1:]
                for a, b in zip(mp, want):
                    assert (a.command, a.frame, a.x, a.y) == (b.command, b.frame, b.x, b.y)
                    assert a.param3 == pytest.approx(b.param3, abs=1e-4)
            else:
                # PX4 files are the wire list (no home line): item for item
                got = [MissionItem(seq=i.seq, frame=i.frame, command=i.command, current=i.current,
                                   autocontinue=i.autocontinue, param1=i.param1, param2=i.param2,
                                   param3=i.param3, param4=i.param4, x=i.x, y=i.y, z=i.z,
                                   mission_type=i.mission_type) for i in mp]
                assert len(got) == len(want)
                assert all(a.same_as(b, param_tol=1e-4, z_tol_m=1e-3, xy_tol=0) and a.frame == b.frame
                           for a, b in zip(got, want))


def test_geojson_and_kml_round_trip():
    plan, fleet, _m, _ = built("default")
    from convoy_mav.export import map_features

    feats = map_features(plan, fleet)
    assert geojson.loads(geojson.dumps(feats)) == feats
    back = kml.loads(kml.dumps(feats))
    assert [(f.kind, f.properties["name"]) for f in back] == [(f.kind, f.properties["name"]) for f in feats]
    for a, b in zip(back, feats):
        assert np.allclose(np.array(a.coords), np.array(b.coords), rtol=0, atol=1e-12)
    with pytest.raises(FormatError, match="FeatureCollection"):
        geojson.loads("{}")
