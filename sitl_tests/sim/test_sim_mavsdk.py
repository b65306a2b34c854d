"""MAVSDK 4.x (a real third-party ground station) uploads, downloads, arms and starts a mission
on a fake vehicle, which then takes off and flies it; the NAV_LOITER_UNLIM it ends in is measured
from MAVSDK's own position telemetry (radius and direction)."""

from __future__ import annotations

import math
import threading
import time
from contextlib import contextmanager

import pytest
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.mission_raw import MissionItem, MissionRaw
from mavsdk.plugins.telemetry import Telemetry
from sim_helpers import CMAC

from convoy_mav import geo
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
def test_mavsdk_uploads_downloads_arms_starts_and_the_loiter_is_flown(autopilot):
    lat, lon, _ = CMAC
    with Fleet(count=1, autopilot=autopilot, speedup=40.0) as fleet, mavsdk_gcs(fleet.ports[0]) as m:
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
        telemetry = Telemetry(system)
        telemetry.set_rate_position(10.0)                      # SET_MESSAGE_INTERVAL on the wire
        a = fleet.vehicles[0].aircraft
        samples, lock = [], threading.Lock()

        def on_position(p, _ud):
            with lock:                                         # sim clock only to pick the window
                samples.append((a.time_s, p.latitude_deg, p.longitude_deg, p.relative_altitude_m))

        telemetry.subscribe_position(on_position)
        Action(system).arm()
        assert a.armed
        mr.start_mission()
        assert a.mode == "AUTO"
        end = time.monotonic() + 30.0
        while time.monotonic() < end and a.time_s < 330.0:
            time.sleep(0.1)
        with lock:
            late = [s for s in samples if s[0] >= 200.0]
        assert a.current_seq == len(items) - 1 and len(late) > 20, (a.current_seq, len(late))
        c = items[-1]
        pts = [geo.geodetic2enu(la, lo, 0.0, c.x / 1e7, c.y / 1e7, 0.0)[:2] for _, la, lo, _ in late]
        radii = [math.hypot(e, n) for e, n in pts]
        mean_r = sum(radii) / len(radii)
        turn = sum(math.remainder(math.atan2(n2, e2) - math.atan2(n1, e1), math.tau)
                   for (e1, n1), (e2, n2) in zip(pts, pts[1:]))
        assert turn > 0                                        # p3 < 0: counter-clockwise
        assert all(abs(s[3] - 80.0) < 3.0 for s in late)
        if autopilot == "px4":
            assert mean_r == pytest.approx(140.0, rel=0.03)    # PX4 holds the commanded radius
        else:                                                  # ArduPlane flies wider (test_sim_loiter)
            assert mean_r == pytest.approx(a.expected_loiter_radius_m(140.0), rel=0.02)
            assert mean_r > 143.0
