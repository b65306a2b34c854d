"""A raw pymavlink ground station for talking to fake vehicles over loopback UDP."""

from __future__ import annotations

import os
import time

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

CMAC = (-35.363262, 149.165237, 584.0)


class Gcs:
    """pymavlink `udpout` client (255/190 by default); always closed by its context manager."""

    def __init__(self, endpoint: str, *, sysid: int = 255, compid: int = 190, key: bytes | None = None,
                 allow_unsigned: bool = False):
        if key is not None:
            # pymavlink re-creates conn.mav (dropping the signing setup) when it first sees a
            # MAVLink 2 packet on a MAVLink 1 connection; start in MAVLink 2 so the key stays
            os.environ["MAVLINK20"] = "1"
        self.conn = mavutil.mavlink_connection(endpoint, source_system=sysid, source_component=compid,
                                               dialect="ardupilotmega")
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True,
                                    allow_unsigned_callback=(lambda mav, msg_id: True) if allow_unsigned else None)
        self.mav = self.conn.mav

    def __enter__(self) -> "Gcs":
        return self

    def __exit__(self, *exc) -> None:
        self.conn.close()

    def hello(self) -> None:
        """A GCS heartbeat: the vehicle replies to whoever spoke last."""
        self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def wait_heartbeat(self, sysid: int | None = None, timeout: float = 5.0):
        end = time.monotonic() + timeout
        next_hello = 0.0
        while time.monotonic() < end:
            if time.monotonic() >= next_hello:
                self.hello()
                next_hello = time.monotonic() + 0.5
            m = self.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
            if m is not None and (sysid is None or m.get_srcSystem() == sysid):
                return m
        return None

    def recv(self, types, timeout: float = 3.0, cond=None, sysid: int | None = None):
        types = [types] if isinstance(types, str) else list(types)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self.conn.recv_match(type=types, blocking=True, timeout=max(0.01, end - time.monotonic()))
            if m is None:
                continue
            if sysid is not None and m.get_srcSystem() != sysid:
                continue
            if cond is None or cond(m):
                return m
        return None

    def drain(self, seconds: float) -> list:
        out = []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            m = self.conn.recv_match(blocking=True, timeout=max(0.01, end - time.monotonic()))
            if m is not None and m.get_type() != "BAD_DATA":
                out.append(m)
        return out

    def command_long(self, target: int, command: int, *params, timeout: float = 3.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.mav.command_long_send(target, 1, command, 0, *p)
        return self.recv("COMMAND_ACK", timeout, cond=lambda m: m.command == command, sysid=target)

    def command_int(self, target: int, command: int, frame: int, p1=0.0, p2=0.0, p3=0.0, p4=0.0,
                    x=0, y=0, z=0.0, timeout: float = 3.0):
        self.mav.command_int_send(target, 1, frame, command, 0, 0, p1, p2, p3, p4, x, y, z)
        return self.recv("COMMAND_ACK", timeout, cond=lambda m: m.command == command, sysid=target)

    def upload(self, target: int, items: list[dict], *, mission_type: int = 0, timeout: float = 10.0,
               retry_s: float = 0.4):
        """Upload MISSION_ITEM_INTs (dicts of fields), resending on silence; returns the final ACK,
        or None if none came (after the last item that can mean the ACK itself was lost)."""
        end = time.monotonic() + timeout
        self.mav.mission_count_send(target, 1, len(items), mission_type)
        last = ("count",)
        final_retries = 0
        while time.monotonic() < end:
            m = self.recv(["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], timeout=retry_s,
                          sysid=target)
            if m is None:
                if last[0] == "item" and last[1] == len(items) - 1:
                    final_retries += 1
                    if final_retries > 4:
                        return None       # final ACK lost: ArduPilot never repeats it
                if last[0] == "count":
                    self.mav.mission_count_send(target, 1, len(items), mission_type)
                else:
                    self.send_item(target, items[last[1]], last[1], mission_type)
                continue
            if m.get_type() == "MISSION_ACK":
                if m.type == mavlink.MAV_MISSION_INVALID_SEQUENCE:
                    continue
                return m
            if m.mission_type != mission_type:
                continue
            self.send_item(target, items[m.seq], m.seq, mission_type)
            last = ("item", m.seq)
        return None

    def send_item(self, target: int, it: dict, seq: int, mission_type: int = 0) -> None:
        self.mav.mission_item_int_send(
            target, 1, seq, it.get("frame", 6), it["command"], it.get("current", 0),
            it.get("autocontinue", 1), it.get("param1", 0.0), it.get("param2", 0.0),
            it.get("param3", 0.0), it.get("param4", 0.0), it.get("x", 0), it.get("y", 0),
            it.get("z", 0.0), mission_type)

    def download(self, target: int, *, mission_type: int = 0, timeout: float = 10.0):
        end = time.monotonic() + timeout
        self.mav.mission_request_list_send(target, 1, mission_type)
        c = self.recv("MISSION_COUNT", timeout=2.0, sysid=target)
        if c is None:
            return None
        items = []
        while len(items) < c.count and time.monotonic() < end:
            self.mav.mission_request_int_send(target, 1, len(items), mission_type)
            m = self.recv("MISSION_ITEM_INT", timeout=0.5, sysid=target,
                          cond=lambda m: m.seq == len(items))
            if m is not None:
                items.append(m)
        self.mav.mission_ack_send(target, 1, 0, mission_type)
        return items if len(items) == c.count else None


def loiter_mission(autopilot: str, lat_deg: float, lon_deg: float, *, radius_m: float,
                   alt_m: float = 100.0, takeoff: bool = False) -> list[dict]:
    """[home placeholder (ArduPilot)], [takeoff], NAV_LOITER_UNLIM at (lat, lon)."""
    x, y = int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7))
    items = []
    if autopilot == "ardupilot":
        items.append(dict(command=16, frame=0, x=x, y=y, z=0.0))
    if takeoff:
        items.append(dict(command=22, frame=6, param1=10.0, x=0, y=0, z=alt_m))
    items.append(dict(command=17, frame=6, param3=radius_m, x=x, y=y, z=alt_m))
    return items


def px4_landing(lat_deg: float, lon_deg: float) -> list[dict]:
    """The landing PX4 fixed-wing demands (MIS_TKO_LAND_REQ = 2): an approach 430 m south at
    30 m, then NAV_LAND at (lat, lon) (glide 4 deg, under FW_LND_ANG 5 deg); after an unlimited
    loiter it is never reached."""
    x, y = int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7))
    return [dict(command=16, frame=6, x=x - int(round(430.0 / 111_195.0 * 1e7)), y=y, z=30.0),
            dict(command=21, frame=6, x=x, y=y, z=0.0)]
