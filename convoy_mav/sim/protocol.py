"""The vehicle side of the MAVLink mission protocol, as a pure state machine.

`MissionServer.handle(msg, now_s)` takes one decoded pymavlink message addressed to this
vehicle and returns the messages the vehicle sends in reply; `tick(now_s)` returns what its
timers send (re-requests, give-ups). No sockets, no threads: tests drive it directly.

Timers are in WALL-clock seconds, never in simulated time. They guard the radio link and the
ground station on the other end, neither of which runs faster when the flight simulation is
sped up: an ArduPilot that gives up after 8 s must give a stalled uploader 8 real seconds at
any speed-up, or a sped-up dry run would fail uploads that work in the field.

Each personality's habits (personality.py) are reproduced from the autopilots' source:
ArduPilot asks with legacy MISSION_REQUEST, NACKs an out-of-sequence or repeated item with
INVALID_SEQUENCE but keeps the upload open, truncates its stored mission to the new count as
soon as MISSION_COUNT arrives and then overwrites items as they come (so an interrupted upload
leaves the first items new, the rest old, and the count is min(old, new) or the number
written if larger), answers DENIED to anybody else while an upload is open, and gives up after
8 s with OPERATION_CANCELLED. Its seq 0 always reads back as its current home. PX4 asks with
MISSION_REQUEST_INT, ignores out-of-sequence items and re-requests every 250 ms, writes the
upload aside and swaps it in on completion (an interrupted upload leaves the old mission), has
a stateful download too, answers MAV_MISSION_ERROR when busy and goes idle after 5 s silence.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from convoy_mav.missions.storage import stored_params
from convoy_mav.sim.personality import Personality

MISSION, FENCE, RALLY, ALL = (mavlink.MAV_MISSION_TYPE_MISSION, mavlink.MAV_MISSION_TYPE_FENCE,
                              mavlink.MAV_MISSION_TYPE_RALLY, mavlink.MAV_MISSION_TYPE_ALL)
MISSION_TYPES = (MISSION, FENCE, RALLY)

_GLOBAL_FRAMES_FLOAT = (0, 3, 10)
_GLOBAL_FRAMES_INT = (5, 6, 11)


@dataclass(frozen=True, kw_only=True)
class WireItem:
    """One stored item, as MISSION_ITEM_INT carries it (x, y = degrees * 1e7 for global frames)."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = MISSION

    def to_json(self) -> dict:
        return {k: (None if isinstance(v, float) and math.isnan(v) else v)
                for k, v in self.__dict__.items()}

    @classmethod
    def from_json(cls, d: dict) -> "WireItem":
        d = dict(d)
        for k in ("param1", "param2", "param3", "param4", "z"):
            d[k] = float("nan") if d.get(k) is None else float(d[k])
        return cls(**d)

    @classmethod
    def from_message(cls, msg) -> "WireItem":
        """From MISSION_ITEM_INT, or legacy float MISSION_ITEM (degrees converted to 1e7 ints)."""
        if msg.get_type() == "MISSION_ITEM":
            frame = msg.frame
            if frame in _GLOBAL_FRAMES_FLOAT + _GLOBAL_FRAMES_INT + (2,):
                x, y = int(round(msg.x * 1e7)), int(round(msg.y * 1e7))
            else:
                x, y = int(round(msg.x)), int(round(msg.y))
        else:
            frame, x, y = msg.frame, int(msg.x), int(msg.y)
        return cls(seq=msg.seq, frame=frame, command=msg.command, current=msg.current,
                   autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2,
                   param3=msg.param3, param4=msg.param4, x=x, y=y, z=msg.z,
                   mission_type=getattr(msg, "mission_type", 0))


# Commands AP_Mission stores without a location (stored_in_location() false).
_AP_NON_LOCATION = frozenset({93, 112, 114, 115, 177, 178, 181, 182, 183, 184, 202, 203, 205, 206,
                              207, 208, 210, 211, 212, 222, 194, 3000, 223})


def ardupilot_stored(item: WireItem) -> WireItem:
    """What ArduPlane's 15-byte command storage gives back for `item` (AP_Mission.cpp:
    mavlink_int_to_mission_cmd then mission_cmd_to_mavlink_int): integer and byte-packed
    parameters, altitude in whole centimetres, float frames (6 -> 3, 5 and 2 -> 0, 11 -> 10)."""
    c, p1, p2, p3, p4 = item.command, item.param1, item.param2, item.param3, item.param4

    def u16(v: float) -> float:
        return float(min(65535, max(0, int(abs(v)) if not math.isnan(v) else 0)))

    location = c not in _AP_NON_LOCATION
    if c == 16:      # plane: p1 (delay) not stored; p2 acceptance, p3 pass-by in one byte each
        p1, p2, p3, p4 = 0.0, float(min(255, u16(p2))), float(min(255, u16(p3))), 0.0
    elif c == 17:    # radius as 16 bits, sign in loiter_ccw
        p1, p2, p3, p4 = 0.0, 0.0, math.copysign(u16(p3), -1.0 if p3 < 0 else 1.0), 0.0
    elif c == 18:    # turns in the low byte, radius in the high byte (x10 above 255 m)
        r = abs(p3)
        stored_r = float(int(r)) if r <= 255 else float(min(255, int(r * 0.1)) * 10)
        p1 = float(min(255, u16(p1)))
        p3 = -stored_r if p3 < 0 else stored_r
        p2, p4 = 0.0, (1.0 if p4 > 0 else 0.0)
    elif c == 19:    # seconds as 16 bits; "no room for radius": only the direction survives
        p1, p2, p3, p4 = u16(p1), 0.0, (-1.0 if p3 < 0 else 1.0), (1.0 if p4 > 0 else 0.0)
    elif c == 31:
        p1, p3, p4 = 0.0, 0.0, (1.0 if p4 > 0 else 0.0)
        p2 = -u16(p2) if p2 < 0 else u16(p2)
    elif c in (20, 189, 191):
        p1 = p2 = p3 = p4 = 0.0
    elif c == 21:
        p1, p2, p3, p4 = u16(p1), 0.0, 0.0, (-1.0 if p4 < 0 else 1.0)
    elif c == 22:
        p1, p2, p3, p4 = u16(p1), 0.0, 0.0, 0.0
    if location:
        frame = {6: 3, 5: 0, 2: 0, 11: 10}.get(item.frame, item.frame)
        z = round(item.z * 100.0) / 100.0
        return replace(item, frame=frame, param1=p1, param2=p2, param3=p3, param4=p4, z=z)
    return replace(item, frame=0, param1=p1, param2=p2, param3=p3, param4=p4)


def px4_stored(item: WireItem) -> WireItem:
    """What PX4 hands back for `item` (mavlink_mission.cpp: parse_ then format_mavlink_mission_item,
    the table in convoy_mav.missions.storage.PX4): params through its mission_item_s fields,
    float32 parameters and altitude, a relative-altitude item in frame 6 (sent as ITEM_INT)."""
    p = stored_params("px4", item.command, (item.param1, item.param2, item.param3, item.param4))
    p = tuple(_f32(v) for v in p)
    frame = {3: 6, 0: 5}.get(item.frame, item.frame)
    return replace(item, frame=frame, param1=p[0], param2=p[1], param3=p[2], param4=p[3], z=_f32(item.z))


def _f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def item_message(item: WireItem, target: tuple[int, int], *, legacy: bool = False,
                 current: int = 0):
    """MISSION_ITEM_INT (or legacy float MISSION_ITEM) carrying `item` to `target` (sysid, compid)."""
    if legacy:
        global_frame = item.frame in _GLOBAL_FRAMES_FLOAT + _GLOBAL_FRAMES_INT
        x = item.x / 1e7 if global_frame else float(item.x)
        y = item.y / 1e7 if global_frame else float(item.y)
        frame = {6: 3, 5: 0, 11: 10}.get(item.frame, item.frame)
        return mavlink.MAVLink_mission_item_message(
            target[0], target[1], item.seq, frame, item.command, current, item.autocontinue,
            item.param1, item.param2, item.param3, item.param4, x, y, item.z, item.mission_type)
    return mavlink.MAVLink_mission_item_int_message(
        target[0], target[1], item.seq, item.frame, item.command, current, item.autocontinue,
        item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z,
        item.mission_type)


def ack(target: tuple[int, int], result: int, mission_type: int):
    return mavlink.MAVLink_mission_ack_message(target[0], target[1], result, mission_type)


def statustext(severity: int, text: str):
    return mavlink.MAVLink_statustext_message(severity, text[:50].encode())


@dataclass
class _Transfer:
    kind: str                  # "upload" | "download"
    partner: tuple[int, int]
    mission_type: int
    count: int
    next_seq: int
    last_recv_s: float
    last_request_s: float
    pending: list[WireItem]
    int_mode: bool = True
    current_seq: int = -1      # the item the upload marks current (PX4's _transfer_current_seq)


class MissionServer:
    """Vehicle side of the mission protocol for one vehicle.

    `store[mission_type]` is the list of stored items (for ArduPilot, store[0][0] is the
    uploaded placeholder of the home slot; reads of seq 0 return `home()` instead).
    `on_change(mission_type)` is called whenever a stored list changed (to persist it and
    hand it to the flight model). `current_seq()` marks the item being flown on download.
    `can_clear()` lets the vehicle refuse MISSION_CLEAR_ALL (ArduPilot: not while in AUTO).
    `storage_ready()` False: MISSION_COUNT is answered NO_SPACE (a vehicle just powered on).
    """

    def __init__(self, personality: Personality, *, capacity: int, home: Callable[[], WireItem],
                 on_change: Callable[[int], None] = lambda t: None,
                 current_seq: Callable[[], int] = lambda: -1,
                 can_clear: Callable[[], bool] = lambda: True,
                 storage_ready: Callable[[], bool] = lambda: True,
                 store: dict[int, list[WireItem]] | None = None):
        self.p = personality
        self.capacity = capacity
        self.home = home
        self.on_change = on_change
        self.current_seq = current_seq
        self.can_clear = can_clear
        self.storage_ready = storage_ready
        self.store: dict[int, list[WireItem]] = {t: [] for t in MISSION_TYPES}
        if store:
            self.store.update({t: list(v) for t, v in store.items()})
        self.transfer: _Transfer | None = None
        self._last_upload_partner: tuple[int, int] | None = None
        self._last_upload_seq = -1        # PX4: re-ACK a duplicate of the final item
        # the item the last completed mission upload marked current, -1 none (PX4 makes it its
        # current item: see take_uploaded_current)
        self._uploaded_current_seq = -1

    # -- queries ---------------------------------------------------------------------------
    @property
    def busy(self) -> bool:
        return self.transfer is not None

    def count(self, mission_type: int = MISSION) -> int:
        n = len(self.store[mission_type])
        if self.p.home_slot and mission_type == MISSION:
            return max(1, n)   # home is always readable (AP write_home_to_storage)
        return n

    def read(self, seq: int, mission_type: int = MISSION) -> WireItem:
        if self.p.home_slot and mission_type == MISSION and seq == 0:
            return replace(self.home(), seq=0, mission_type=MISSION)
        item = self.store[mission_type][seq]
        if mission_type != MISSION:
            return item
        if self.p.name == "ardupilot":
            return ardupilot_stored(item)
        return px4_stored(item)

    def take_uploaded_current(self) -> int:
        """The seq the last completed mission upload marked current (-1: none), once. PX4 makes
        it the current item (mavlink_mission.cpp handle_mission_item: `if (wp.current)
        _transfer_current_seq = wp.seq`, then update_active_mission with it)."""
        seq, self._uploaded_current_seq = self._uploaded_current_seq, -1
        return seq

    def mission_items(self) -> list[WireItem]:
        """The mission as it reads back (ArduPilot: item 0 is the current home)."""
        return [self.read(i) for i in range(self.count(MISSION))] if self.count(MISSION) else []

    # -- entry points ----------------------------------------------------------------------
    def handle(self, msg, now_s: float) -> list:
        t = msg.get_type()
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        fn = {"MISSION_COUNT": self._on_count, "MISSION_ITEM_INT": self._on_item,
              "MISSION_ITEM": self._on_item, "MISSION_REQUEST_LIST": self._on_request_list,
              "MISSION_REQUEST_INT": self._on_request, "MISSION_REQUEST": self._on_request,
              "MISSION_CLEAR_ALL": self._on_clear, "MISSION_ACK": self._on_ack}.get(t)
        return fn(msg, src, now_s) if fn else []

    def tick(self, now_s: float) -> list:
        tr = self.transfer
        if tr is None:
            return []
        if now_s - tr.last_recv_s > self.p.transfer_timeout_s:
            return self._give_up(now_s)
        if tr.kind == "upload" and now_s - tr.last_request_s > self.p.rerequest_s:
            tr.last_request_s = now_s
            return [self._request(tr)]
        return []

    # -- upload ----------------------------------------------------------------------------
    def _request(self, tr: _Transfer):
        if self.p.legacy_request or not tr.int_mode:
            return mavlink.MAVLink_mission_request_message(tr.partner[0], tr.partner[1],
                                                           tr.next_seq, tr.mission_type)
        return mavlink.MAVLink_mission_request_int_message(tr.partner[0], tr.partner[1],
                                                           tr.next_seq, tr.mission_type)

    def _on_count(self, msg, src, now_s):
        mtype = getattr(msg, "mission_type", 0)
        if mtype not in MISSION_TYPES:
            return [ack(src, mavlink.MAV_MISSION_INVALID if self.p.name == "px4"
                        else mavlink.MAV_MISSION_UNSUPPORTED, mtype)]
        tr = self.transfer
        if tr is not None:
            if tr.kind == "upload" and tr.partner == src:
                if self.p.name == "px4":
                    if tr.next_seq == 0:                 # our first request was lost
                        tr.last_recv_s = tr.last_request_s = now_s
                        return [self._request(tr)]
                    return [statustext(2, "WPM: REJ. CMD: Busy"),
                            ack(src, mavlink.MAV_MISSION_ERROR, mtype)]
                self.transfer = None                      # ArduPilot: same GCS may restart
            else:
                out = [ack(src, self.p.busy_result, mtype)]
                if self.p.name == "px4":
                    out.insert(0, statustext(2, "WPM: IGN MISSION_COUNT: Busy"))
                return out
        if msg.count > self.capacity or not self.storage_ready():
            # right after power-on ArduPlane's mission storage is not ready and it answers
            # NO_SPACE for a moment (seen on ArduPlane SITL)
            out = [ack(src, mavlink.MAV_MISSION_NO_SPACE, mtype)]
            if self.p.name == "ardupilot":
                out.append(statustext(4, f"Only {self.capacity if self.storage_ready() else 0} items are supported"))
            return out
        if msg.count == 0:
            self.store[mtype] = []
            self.on_change(mtype)
            return [ack(src, mavlink.MAV_MISSION_ACCEPTED, mtype)]
        if not self.p.atomic_upload:
            # AP MissionItemProtocol_Waypoints::truncate: the old mission is cut to the new count
            if len(self.store[mtype]) > msg.count:
                self.store[mtype] = self.store[mtype][:msg.count]
                self.on_change(mtype)
        self.transfer = _Transfer(kind="upload", partner=src, mission_type=mtype, count=msg.count,
                                  next_seq=0, last_recv_s=now_s, last_request_s=now_s, pending=[])
        return [self._request(self.transfer)]

    def _on_item(self, msg, src, now_s):
        mtype = getattr(msg, "mission_type", 0)
        tr = self.transfer
        if tr is None or tr.kind != "upload":
            if self.p.name == "px4":
                if tr is None and src == self._last_upload_partner and msg.seq == self._last_upload_seq:
                    # duplicate of the final item: the GCS lost our ACK
                    return [ack(src, mavlink.MAV_MISSION_ACCEPTED, mtype)]
                return [statustext(2, "IGN MISSION_ITEM: No transfer" if tr is None else "IGN MISSION_ITEM: Busy"),
                        ack(src, mavlink.MAV_MISSION_ERROR, mtype)]
            return []                                     # ArduPilot: not receiving, ignored
        if self.p.name == "px4":
            if src != tr.partner:
                return [statustext(2, "REJ. MIS ITEM: partner id mismatch")]
            if mtype != tr.mission_type:
                return [ack(src, mavlink.MAV_MISSION_ERROR, mtype)]
            tr.last_recv_s = now_s
            tr.int_mode = msg.get_type() == "MISSION_ITEM_INT"
            if msg.seq != tr.next_seq:
                return []                                 # ignored; the retry timer re-requests
        else:
            if mtype != tr.mission_type:
                return []                                 # routed to a protocol that is idle
            if msg.seq != tr.next_seq:
                return [ack(src, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype)]
            if src != tr.partner:
                return [ack(src, mavlink.MAV_MISSION_DENIED, mtype)]
        item = WireItem.from_message(msg)
        result = self.p.check_item(command=item.command, frame=item.frame, mission_type=mtype)
        if result == mavlink.MAV_MISSION_ACCEPTED and self.p.name == "ardupilot":
            result = _ardupilot_sanity(item)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            self.transfer = None
            if not self.p.atomic_upload:
                self.on_change(mtype)
            out = [ack(src, result, mtype)]
            if self.p.name == "px4":
                out.insert(0, statustext(2, "IGN MISSION_ITEM: Invalid item"))
            return out
        if item.current:
            tr.current_seq = item.seq
        item = replace(item, mission_type=mtype, current=0)
        if self.p.atomic_upload:
            tr.pending.append(item)
        else:                                             # ArduPilot: written as it arrives
            stored = self.store[mtype]
            if item.seq < len(stored):
                stored[item.seq] = item
            else:
                stored.append(item)
        tr.next_seq += 1
        tr.last_recv_s = tr.last_request_s = now_s
        if tr.next_seq < tr.count:
            return [self._request(tr)]
        # complete
        self.transfer = None
        self._last_upload_partner, self._last_upload_seq = src, item.seq
        if self.p.atomic_upload:
            self.store[mtype] = tr.pending
        if mtype == MISSION:
            self._uploaded_current_seq = tr.current_seq
        self.on_change(mtype)
        out = [ack(src, mavlink.MAV_MISSION_ACCEPTED, mtype)]
        if self.p.name == "ardupilot" and mtype == MISSION:
            out.append(statustext(6, "Flight plan received"))
        return out

    def _give_up(self, now_s):
        tr = self.transfer
        self.transfer = None
        if tr.kind == "upload" and not self.p.atomic_upload:
            self.on_change(tr.mission_type)
        out = []
        if self.p.name == "px4":
            out.append(statustext(2, "Operation timeout"))
        elif tr.kind == "upload":
            out.append(statustext(4, "Mission upload timeout"))
        if self.p.cancel_ack_on_timeout and tr.kind == "upload":
            out.append(ack(tr.partner, mavlink.MAV_MISSION_OPERATION_CANCELLED, tr.mission_type))
        return out

    # -- download --------------------------------------------------------------------------
    def _on_request_list(self, msg, src, now_s):
        mtype = getattr(msg, "mission_type", 0)
        if mtype not in MISSION_TYPES:
            return [ack(src, mavlink.MAV_MISSION_UNSUPPORTED, mtype)]
        tr = self.transfer
        n = self.count(mtype)
        if self.p.name == "px4":
            if tr is not None and tr.kind == "download" and tr.next_seq >= tr.count:
                self.transfer = tr = None                 # finished, ACK lost: start again
            if tr is not None and not (tr.kind == "download" and tr.partner == src
                                       and tr.mission_type == mtype):
                return [statustext(6, "Mission download request ignored, already active")]
            self.transfer = _Transfer(kind="download", partner=src, mission_type=mtype, count=n,
                                      next_seq=0, last_recv_s=now_s, last_request_s=now_s, pending=[])
            return [mavlink.MAVLink_mission_count_message(src[0], src[1], n, mtype)]
        if tr is not None:
            return [ack(src, self.p.busy_result, mtype)]
        return [mavlink.MAVLink_mission_count_message(src[0], src[1], n, mtype)]

    def _on_request(self, msg, src, now_s):
        mtype = getattr(msg, "mission_type", 0)
        legacy = msg.get_type() == "MISSION_REQUEST"
        seq = msg.seq
        tr = self.transfer
        if self.p.name == "px4":
            if tr is None:
                return []                                 # "silently ignore" (buggy OSDs)
            if tr.kind != "download" or src != tr.partner:
                return [statustext(2, "WPM: REJ. CMD: Busy")]
            if mtype != tr.mission_type:
                return []
            tr.last_recv_s = now_s
            if seq == tr.next_seq and seq < tr.count:
                tr.next_seq += 1
            elif seq != tr.next_seq - 1:
                self.transfer = None
                return [ack(src, mavlink.MAV_MISSION_ERROR, mtype),
                        statustext(2, "WPM: REJ. CMD: Req. WP was unexpected")]
            if seq >= self.count(mtype):
                self.transfer = None
                return [ack(src, mavlink.MAV_MISSION_ERROR, mtype)]
            cur = 1 if (mtype == MISSION and seq == self.current_seq()) else 0
            return [item_message(self.read(seq, mtype), src, legacy=legacy, current=cur)]
        # ArduPilot: stateless download, refused while an upload is open
        if tr is not None:
            return [ack(src, self.p.busy_result, mtype)]
        n = self.count(mtype)
        if seq >= n and not (mtype == MISSION and seq == 0):
            return [mavlink.MAVLink_mission_count_message(src[0], src[1], n, mtype),
                    ack(src, mavlink.MAV_MISSION_ERROR, mtype)]
        cur = 1 if (mtype == MISSION and seq == self.current_seq()) else 0
        return [item_message(self.read(seq, mtype), src, legacy=legacy, current=cur)]

    def _on_ack(self, msg, src, now_s):
        """A GCS's MISSION_ACK. PX4: ends a download, and cancels an upload (OPERATION_CANCELLED,
        old mission kept) or flips between REQUEST_INT and REQUEST (UNSUPPORTED). ArduPilot has
        no cancel: an upload it is receiving just runs into its 8 s timeout."""
        tr = self.transfer
        if tr is None or src != tr.partner or self.p.name != "px4":
            return []
        if tr.kind == "download":
            self.transfer = None
        elif msg.type == mavlink.MAV_MISSION_OPERATION_CANCELLED:
            self.transfer = None
        elif msg.type == mavlink.MAV_MISSION_UNSUPPORTED:
            tr.int_mode = not tr.int_mode
            tr.last_request_s = now_s
            return [self._request(tr)]
        return []

    # -- clear -----------------------------------------------------------------------------
    def _on_clear(self, msg, src, now_s):
        mtype = getattr(msg, "mission_type", 0)
        if self.transfer is not None:
            if self.p.name == "px4":
                return [statustext(2, "WPM: IGN CLEAR CMD: Busy")]
            return [ack(src, mavlink.MAV_MISSION_ERROR, mtype)]
        types = MISSION_TYPES if mtype == ALL else (mtype,)
        if mtype != ALL and mtype not in MISSION_TYPES:
            return [ack(src, mavlink.MAV_MISSION_UNSUPPORTED, mtype)]
        if MISSION in types and not self.can_clear():
            return [ack(src, mavlink.MAV_MISSION_ERROR, mtype)]
        for t in types:
            self.store[t] = []
            self.on_change(t)
        return [ack(src, mavlink.MAV_MISSION_ACCEPTED, mtype)]


def _ardupilot_sanity(item: WireItem) -> int:
    """AP_Mission::sanity_check_params: NaN only in p4 of WAYPOINT/LAND/TAKEOFF, never inf."""
    nan_ok_p4 = item.command in (16, 21, 22, 84)
    for i, v in enumerate((item.param1, item.param2, item.param3, item.param4)):
        if math.isinf(v) or (math.isnan(v) and not (i == 3 and nan_ok_p4)):
            return mavlink.MAV_MISSION_INVALID_PARAM1 + i
    if item.command == 0:
        return mavlink.MAV_MISSION_INVALID
    return mavlink.MAV_MISSION_ACCEPTED
