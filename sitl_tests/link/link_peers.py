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

    def __init__(self, sysid: int):
        from mavsdk import Configuration, Mavsdk
        from mavsdk.plugins.mission_raw_server import MissionRawServer

        self.sysid = sysid
        self.port = free_udp_port()
        self.mavsdk = Mavsdk(Configuration.create_manual(sysid, 1, True))
        res = self.mavsdk.add_any_connection(f"udpin://127.0.0.1:{self.port}")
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
        return f"udpout:127.0.0.1:{self.port}"

    def wait_mission(self, timeout_s: float = 5.0):
        assert self._got.wait(timeout_s), "MissionRawServer never reported an incoming mission"
        return self.incoming[-1]

    def close(self):
        self.mavsdk.destroy()


@contextmanager
def mavsdk_vehicle(sysid: int = 1):
    v = MavsdkVehicle(sysid)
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
    while len(items) < n - 1:
        i = len(items)
        items.append(MissionItem(seq=i, command=16, x=deg_to_e7(lat0 + i * 4e-4 + tag * 1e-6), y=deg_to_e7(lon0 + i * 3e-4),
                                 z=100.0 + i))
    items.append(MissionItem(seq=n - 1, command=17, param3=-(150.0 + tag), x=deg_to_e7(lat0 + 0.01),
                             y=deg_to_e7(lon0), z=120.0))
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
    plan = {"launch": {"lat_deg": launch[0], "lon_deg": launch[1]}, "lap_s": 60.0, "aircraft": aircraft}
    if extra:
        plan.update(extra)
    (root / "plan.json").write_text(json.dumps(plan, indent=1))
    return root
