"""Peers for the link tests: real MAVLink peers on 127.0.0.1 (MAVSDK's MissionRawServer,
the project's fake vehicles), each stopped in a finally."""

from __future__ import annotations

import socket
import threading
from contextlib import contextmanager

def free_udp_port() -> int:
    # same as sitl_tests/conftest.py's; this conftest cannot import that one by name
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class MavsdkVehicle:
    """MAVSDK 4.x as an autopilot component (a real third-party mission server) on udpin."""

    def __init__(self, sysid: int, url: str | None = None, endpoint: str | None = None):
        """Default: MAVSDK listens on udpin and we connect with udpout. `url` (MAVSDK's form) and
        `endpoint` (ours) override, e.g. tcpin:// + tcp: or udpout:// + udpin:."""
        from mavsdk import Configuration, Mavsdk
        from mavsdk.plugins.mission_raw_server import MissionRawServer

        self.sysid = sysid
        self.port = free_udp_port()
        self._endpoint = endpoint or f"udpout:127.0.0.1:{self.port}"
        self.mavsdk = Mavsdk(Configuration.create_manual(sysid, 1, True))
        res = self.mavsdk.add_any_connection(url or f"udpin://127.0.0.1:{self.port}")
        assert int(res) == 0, res
        self.server = MissionRawServer(self.mavsdk.server_component())
        self.incoming: list = []
        self.cleared: list = []
        self.current: list = []
        self._got = threading.Event()
        self.server.subscribe_incoming_mission(self._on_mission)
        self.server.subscribe_clear_all(lambda *a: self.cleared.append(a))
        self.server.subscribe_current_item_changed(lambda *a: self.current.append(a))

    def _on_mission(self, result, plan, *rest):
        self.incoming.append((result, plan))
        self._got.set()

    @property
    def endpoint(self) -> str:
        return self._endpoint

    def wait_mission(self, timeout_s: float = 5.0):
        assert self._got.wait(timeout_s), "MissionRawServer never reported an incoming mission"
        return self.incoming[-1]

    def close(self):
        self.mavsdk.destroy()


@contextmanager
def mavsdk_vehicle(sysid: int = 1, url: str | None = None, endpoint: str | None = None):
    v = MavsdkVehicle(sysid, url, endpoint)
    try:
        yield v
    finally:
        v.close()


# -- plan directories as `convoy-mav plan --out` writes them (plan.json + .waypoints) ----------
LAUNCH = (-35.363262, 149.165237)


def mission_items(autopilot: str, n: int = 10, lat0: float = LAUNCH[0], lon0: float = LAUNCH[1],
                  tag: float = 0.0):
    """An n-item mission in the autopilot's dialect: ArduPilot's starts with the seq-0 home slot.
    `tag` shifts the loiter radius so two missions differ."""
    from convoy_mav.missions.items import MissionItem, deg_to_e7

    items = []
    if autopilot == "ardupilot":
        items.append(MissionItem(seq=0, command=16, frame=0, x=deg_to_e7(lat0), y=deg_to_e7(lon0), z=584.0))
    items.append(MissionItem(seq=len(items), command=22, param1=15.0, z=80.0,
                             x=deg_to_e7(lat0), y=deg_to_e7(lon0)))
    # PX4 (MIS_TKO_LAND_REQ 2) needs a landing after the loiter: approach 430 m south, land
    landing = 2 if autopilot == "px4" else 0
    while len(items) < n - 1 - landing:
        i = len(items)
        items.append(MissionItem(seq=i, command=16, x=deg_to_e7(lat0 + i * 4e-4 + tag * 1e-6), y=deg_to_e7(lon0 + i * 3e-4),
                                 z=100.0 + i))
    items.append(MissionItem(seq=len(items), command=17, param3=-(150.0 + tag), x=deg_to_e7(lat0 + 0.01),
                             y=deg_to_e7(lon0), z=120.0))
    if landing:
        items.append(MissionItem(seq=len(items), command=16, x=deg_to_e7(lat0 - 430.0 / 111_195.0),
                                 y=deg_to_e7(lon0), z=30.0))
        items.append(MissionItem(seq=len(items), command=21, x=deg_to_e7(lat0), y=deg_to_e7(lon0), z=0.0))
    return items


def make_plan_dir(root, names_sysids: list[tuple[str, int | None]], autopilot: str = "ardupilot",
                  n_items: int = 10, launch=LAUNCH, tag: float = 0.0, extra: dict | None = None):
    import json
    from pathlib import Path

    from convoy_mav.formats import waypoints

    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    aircraft = []
    for i, (name, sysid) in enumerate(names_sysids):
        (root / f"{name}.waypoints").write_text(waypoints.dumps(mission_items(autopilot, n_items, tag=tag + i)))
        ac = {"name": name, "autopilot": autopilot, "entry_offset_s": 0.0,
              "files": {"waypoints": f"{name}.waypoints", "qgc_plan": f"{name}.plan"}}
        if sysid is not None:
            ac["sysid"] = sysid
        aircraft.append(ac)
    plan = {"launch_lat_deg": launch[0], "launch_lon_deg": launch[1], "lap_s": 60.0, "aircraft": aircraft}
    if extra:
        plan.update(extra)
    (root / "plan.json").write_text(json.dumps(plan, indent=1))
    return root


def make_start_plan_dir(root, n: int = 5, autopilot: str = "ardupilot", launch=LAUNCH, radius_m: float = 150.0,
                        circle_north_m: float = 900.0, airspeed_mps: float = 22.0, sensor_radius_m: float = 60.0,
                        limits_mps=(18.0, 26.0), staging_north_m: float | None = None,
                        release_at_s: float = 90.0):
    """A plan dir for start/phase tests: n aircraft on one CCW circle, started from the same field
    one after another, lap/n apart (so identical flights shifted by the schedule). plan.json has
    the fields export.plan_document writes that start needs.

    With `staging_north_m`: release timing (form b). All start together and hold on a staging
    LOITER_UNLIM of radius R/n (one staging lap = lap/n, so aircraft released lap/n apart leave
    it from the same point); each is released to the circle at release_at_s + i*lap/n."""
    import json
    import math
    from pathlib import Path

    from convoy_mav.formats import waypoints
    from convoy_mav.geo import enu2geodetic
    from convoy_mav.missions.items import MissionItem, deg_to_e7

    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    clat, clon, _ = enu2geodetic(0.0, circle_north_m, 0.0, launch[0], launch[1], 584.0)
    vlat, vlon, _ = enu2geodetic(0.0, circle_north_m + 0.9 * radius_m, 0.0, launch[0], launch[1], 584.0)
    lap_s = 2 * math.pi * radius_m / airspeed_mps
    items = []
    if autopilot == "ardupilot":
        items.append(MissionItem(seq=0, command=16, frame=0, x=deg_to_e7(launch[0]), y=deg_to_e7(launch[1]), z=584.0))
    items.append(MissionItem(seq=len(items), command=22, param1=15.0, z=40.0, x=deg_to_e7(launch[0]),
                             y=deg_to_e7(launch[1])))
    release_seq = None
    if staging_north_m is not None:
        slat, slon, _ = enu2geodetic(0.0, staging_north_m, 0.0, launch[0], launch[1], 584.0)
        items.append(MissionItem(seq=len(items), command=17, param3=-radius_m / n, x=deg_to_e7(slat),
                                 y=deg_to_e7(slon), z=100.0))
        release_seq = len(items)
    items.append(MissionItem(seq=len(items), command=17, param3=-radius_m,
                             x=deg_to_e7(clat), y=deg_to_e7(clon), z=100.0))
    if autopilot == "px4":
        # the landing PX4's feasibility check demands (MIS_TKO_LAND_REQ 2), never reached
        alat, alon, _ = enu2geodetic(0.0, -430.0, 0.0, launch[0], launch[1], 584.0)
        items.append(MissionItem(seq=len(items), command=16, x=deg_to_e7(alat), y=deg_to_e7(alon), z=30.0))
        items.append(MissionItem(seq=len(items), command=21, x=deg_to_e7(launch[0]), y=deg_to_e7(launch[1]), z=0.0))
    aircraft, schedule = [], []
    for i in range(n):
        name = f"uav{i + 1}"
        (root / f"{name}.waypoints").write_text(waypoints.dumps(items))
        aircraft.append({"name": name, "sysid": i + 1, "autopilot": autopilot,
                         "files": {"waypoints": f"{name}.waypoints", "qgc_plan": f"{name}.plan"},
                         "center_lat_deg": clat, "center_lon_deg": clon, "radius_m": radius_m,
                         "direction": "ccw", "airspeed_mps": airspeed_mps,
                         "phase_rad": (-2 * math.pi * i / n) % (2 * math.pi),
                         "entry_offset_s": i * lap_s / n,
                         "airspeed_min_mps": limits_mps[0], "airspeed_max_mps": limits_mps[1]})
        if release_seq is None:
            schedule.append({"name": name, "start_s": i * lap_s / n, "release_s": None, "release_seq": None,
                             "first_entry_s": 100.0 + i * lap_s / n})
        else:
            schedule.append({"name": name, "start_s": 0.0, "release_s": release_at_s + i * lap_s / n,
                             "release_seq": release_seq, "first_entry_s": release_at_s + 60 + i * lap_s / n})
    plan = {"launch_lat_deg": launch[0], "launch_lon_deg": launch[1], "launch_alt_amsl_m": 584.0,
            "convoy_lat_deg": vlat, "convoy_lon_deg": vlon, "sensor_radius_m": sensor_radius_m,
            "lap_s": lap_s, "direction": "ccw", "wind": None,
            "missions": {"timing": "mission" if release_seq is None else "release", "t_entry_s": 0.0,
                         "lap_s": lap_s}, "schedule": schedule,
            "aircraft": aircraft}
    (root / "plan.json").write_text(json.dumps(plan, indent=1))
    return root


# -- reading and setting a fake vehicle's stored mission (its state, not over the link) ------
def held(fleet_vehicle):
    from convoy_mav.missions.items import MissionItem
    return [MissionItem(**{k: getattr(w, k) for k in MissionItem.__dataclass_fields__}) for w in fleet_vehicle.mission]


def preload(fleet_vehicle, items):
    """Put a mission on a fake vehicle directly (its state before the test)."""
    from convoy_mav.sim.protocol import WireItem
    fleet_vehicle.load_mission([WireItem(**{k: getattr(i, k) for k in WireItem.__dataclass_fields__})
                                for i in items])
