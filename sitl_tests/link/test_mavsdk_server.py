"""The ground side against a real third-party mission server: MAVSDK's MissionRawServer."""

from __future__ import annotations

import pytest

from convoy_mav.link.backends import MavsdkBackend, PymavlinkBackend
from convoy_mav.link.connection import GroundStation
from convoy_mav.link.errors import SigningError
from convoy_mav.link.protocol import MissionClient, same_mission
from convoy_mav.missions.items import MissionItem, deg_to_e7
from link_peers import mavsdk_vehicle


def circle_mission(n: int = 10, lat0: float = -35.363261, lon0: float = 149.165230) -> list[MissionItem]:
    items = [MissionItem(seq=0, command=22, current=1, param1=15, z=60.0,
                         x=deg_to_e7(lat0), y=deg_to_e7(lon0))]
    for i in range(1, n - 1):
        items.append(MissionItem(seq=i, command=16, x=deg_to_e7(lat0 + i * 1e-3),
                                 y=deg_to_e7(lon0 - i * 7e-4), z=60.0 + i))
    items.append(MissionItem(seq=n - 1, command=17, param3=-182.0, x=deg_to_e7(lat0 + 0.01),
                             y=deg_to_e7(lon0), z=120.0))
    return items


@pytest.mark.timeout(30)
def test_pymavlink_client_round_trip_against_mavsdk_server(mavsdk_server):
    items = circle_mission(10)
    with GroundStation([mavsdk_server.endpoint]) as gs:
        link, info = gs.require([7], timeout_s=5)[7]
        assert info.compid == 1
        client = MissionClient(link, 7, info.compid)
        res = client.upload(items)
        assert res.acked and res.count == 10
        # the server's own view of what arrived
        result, plan = mavsdk_server.wait_mission()
        assert [it.command for it in plan.mission_items] == [it.command for it in items]
        assert [it.x for it in plan.mission_items] == [it.x for it in items]
        got = client.download()
        assert same_mission(items, got, "generic") is None
        client.set_current(3)
        client.clear()
        assert client.download() == []


@pytest.mark.timeout(30)
def test_mavsdk_backend_round_trip_against_mavsdk_server(mavsdk_server):
    items = circle_mission(10)
    with MavsdkBackend([mavsdk_server.endpoint]) as be:
        v = be.vehicles([7], timeout_s=5)[7]
        v.upload(items)
        got = v.download()
        assert same_mission(items, got, "generic") is None
        result, plan = mavsdk_server.wait_mission()
        assert len(plan.mission_items) == 10


@pytest.mark.timeout(20)
def test_missions_only_go_to_the_addressed_system():
    """Two servers; an upload to sysid 7 must leave sysid 8 untouched."""
    with mavsdk_vehicle(7) as a, mavsdk_vehicle(8) as b:
        with PymavlinkBackend([a.endpoint, b.endpoint]) as be:
            vs = be.vehicles([7, 8], timeout_s=5)
            vs[7].upload(circle_mission(6))
            assert same_mission(circle_mission(6), vs[7].download(), "generic") is None
            assert vs[8].download() == []
            assert b.incoming == []


def test_mavsdk_backend_refuses_signing():
    with pytest.raises(SigningError, match="MAVSDK has no MAVLink 2 signing"):
        MavsdkBackend(["udpout:127.0.0.1:9"], signing_key=b"k" * 32)


def _tcp_port() -> int:
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.timeout(30)
@pytest.mark.parametrize("kind", ["tcp", "udpin"])
def test_other_connection_kinds(kind):
    """tcp: (pymavlink client to a listening vehicle) and udpin: (we listen, the vehicle sends)."""
    from link_peers import free_udp_port
    if kind == "tcp":
        port = _tcp_port()
        url, ep = f"tcpin://127.0.0.1:{port}", f"tcp:127.0.0.1:{port}"
    else:
        port = free_udp_port()
        url, ep = f"udpout://127.0.0.1:{port}", f"udpin:127.0.0.1:{port}"
    items = circle_mission(6)
    with mavsdk_vehicle(9, url=url, endpoint=ep) as v:
        with PymavlinkBackend([ep]) as be:
            veh = be.vehicles([9], timeout_s=8)[9]
            veh.upload(items)
            assert same_mission(items, veh.download(), "generic") is None
        assert len(v.wait_mission()[1].mission_items) == 6
