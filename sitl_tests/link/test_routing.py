"""Connection strings and per-target routing (pure: real pymavlink messages, no sockets)."""

from __future__ import annotations

import pytest

from convoy_mav.errors import LinkError
from convoy_mav.link.connection import GCS_COMPID, GCS_SYSID, Endpoint, Inbox, mavutil, parse_endpoint


def _decoded(msg, src_sys: int, src_comp: int):
    """Pack as the vehicle would and parse back, so header fields are real."""
    mav = mavutil.mavlink.MAVLink(None, srcSystem=src_sys, srcComponent=src_comp)
    return mav.decode(bytearray(msg.pack(mav)))


@pytest.mark.parametrize("text,kind,address,baud", [
    ("udpin:0.0.0.0:14550", "udpin", "0.0.0.0:14550", 57600),
    ("udpout:127.0.0.1:14551", "udpout", "127.0.0.1:14551", 57600),
    ("tcp:127.0.0.1:5760", "tcp", "127.0.0.1:5760", 57600),
    ("/dev/ttyACM0,115200", "serial", "/dev/ttyACM0", 115200),
    ("/dev/ttyUSB1", "serial", "/dev/ttyUSB1", 57600),
])
def test_connection_strings_as_pymavlink_writes_them(text, kind, address, baud):
    assert parse_endpoint(text) == Endpoint(kind, address, baud)


def test_mavsdk_spelling_of_the_same_endpoints():
    assert parse_endpoint("udpout:127.0.0.1:14551").mavsdk_url == "udpout://127.0.0.1:14551"
    assert parse_endpoint("tcp:127.0.0.1:5760").mavsdk_url == "tcpout://127.0.0.1:5760"
    assert parse_endpoint("/dev/ttyACM0,115200").mavsdk_url == "serial:///dev/ttyACM0:115200"


@pytest.mark.parametrize("text,msg", [
    ("udp-out:127.0.0.1", "not a connection string; expected udpin:HOST:PORT"),
    ("udpout:127.0.0.1:99999", "port 99999 out of range"),
    ("/dev/ttyACM0,fast", "baud 'fast' is not a number"),
])
def test_bad_connection_strings_are_one_line_errors(text, msg):
    with pytest.raises(LinkError, match=msg) as ei:
        parse_endpoint(text)
    assert "\n" not in str(ei.value)


def test_inbox_takes_only_its_vehicle_and_messages_for_this_gcs():
    m = mavutil.mavlink
    box = Inbox(3, 1, ("MISSION_REQUEST_INT",))
    ok = _decoded(m.MAVLink_mission_request_int_message(GCS_SYSID, GCS_COMPID, 4, 0), 3, 1)
    broadcast = _decoded(m.MAVLink_mission_request_int_message(0, 0, 5, 0), 3, 1)
    other_gcs = _decoded(m.MAVLink_mission_request_int_message(254, GCS_COMPID, 6, 0), 3, 1)
    other_comp = _decoded(m.MAVLink_mission_request_int_message(GCS_SYSID, 191, 7, 0), 3, 1)
    other_vehicle = _decoded(m.MAVLink_mission_request_int_message(GCS_SYSID, GCS_COMPID, 8, 0), 4, 1)
    camera = _decoded(m.MAVLink_mission_request_int_message(GCS_SYSID, GCS_COMPID, 9, 0), 3, 100)
    wrong_type = _decoded(m.MAVLink_mission_ack_message(GCS_SYSID, GCS_COMPID, 0, 0), 3, 1)
    for msg in (ok, broadcast, other_gcs, other_comp, other_vehicle, camera, wrong_type):
        box.offer(msg)
    got = []
    while (msg := box.get(0.0)) is not None:
        got.append(msg.seq)
    assert got == [4, 5]
