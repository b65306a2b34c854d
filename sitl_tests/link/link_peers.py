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
