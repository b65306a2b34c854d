"""MAVSDK 4.x (a real third-party ground station) uploads, downloads, arms and starts a mission
on a fake vehicle, which then takes off and flies it."""

from __future__ import annotations

import time
from contextlib import contextmanager

import pytest
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.mission_raw import MissionItem, MissionRaw
from sim_helpers import CMAC

from convoy_mav.sim.fleet import Fleet

pytestmark = pytest.mark.timeout(60)


@contextmanager
def mavsdk_gcs(port: int):
    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        m.add_any_connection(f"udpout://127.0.0.1:{port}")
        yield m
    finally:
        m.destroy()


def _items(autopilot: str, lat: float, lon: float) -> list[MissionItem]:
    x, y = int(round(lat * 1e7)), int(round(lon * 1e7))
    items = []
    if autopilot == "ardupilot":        # the home placeholder ArduPilot reserves seq 0 for
        items.append(dict(frame=0, command=16, x=x, y=y, z=0.0, p3=0.0))
    items.append(dict(frame=6, command=22, x=0, y=0, z=80.0, p3=0.0))
    items.append(dict(frame=6, command=17, x=x + 20000, y=y, z=80.0, p3=-140.0))
    return [MissionItem(seq=i, frame=d["frame"], command=d["command"], current=1 if i == 0 else 0,
                        autocontinue=1, param1=0.0, param2=0.0, param3=d["p3"], param4=0.0,
                        x=d["x"], y=d["y"], z=d["z"], mission_type=0) for i, d in enumerate(items)]


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_mavsdk_uploads_downloads_arms_and_starts(autopilot):
    lat, lon, _ = CMAC
    with Fleet(count=1, autopilot=autopilot, speedup=20.0) as fleet, mavsdk_gcs(fleet.ports[0]) as m:
        system = m.first_autopilot(10.0)
        assert system is not None
        mr = MissionRaw(system)
        items = _items(autopilot, lat, lon)
        mr.upload_mission(items)
        got = mr.download_mission()
        assert [(i.command, i.x, i.y, i.z, i.param3) for i in got][1:] == \
            [(i.command, i.x, i.y, i.z, i.param3) for i in items][1:]
        if autopilot == "ardupilot":
            assert [i.frame for i in got] == [0, 3, 3]          # ArduPilot returns float frames
            assert (got[0].x, got[0].y) == (round(lat * 1e7), round(lon * 1e7))   # its home
        else:
            assert [i.frame for i in got] == [6, 6]
        Action(system).arm()
        assert fleet.vehicles[0].aircraft.armed
        mr.start_mission()
        a = fleet.vehicles[0].aircraft
        assert a.mode == "AUTO"
        loiter_seq = len(items) - 1
        end = time.monotonic() + 20.0
        while time.monotonic() < end and not (a.current_seq == loiter_seq and a.relative_alt_m > 60):
            time.sleep(0.2)
        assert a.current_seq == loiter_seq and a.relative_alt_m > 60, (a.current_seq, a.relative_alt_m)
