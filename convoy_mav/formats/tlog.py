"""MAVLink telemetry logs (.tlog): read flown tracks, write logs.

A .tlog is a sequence of records, each an 8-byte big-endian timestamp (microseconds since the
Unix epoch) followed by one MAVLink packet, as written by MAVProxy, QGroundControl and Mission
Planner. Reading goes through pymavlink's own tlog reader (``mavutil.mavlink_connection``), so
what we measure is what those tools see.
"""

from __future__ import annotations

import os
import struct
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from convoy_mav import geo
from convoy_mav.errors import FormatError

_UNKNOWN_HDG = 65535


@dataclass(frozen=True, eq=False)
class Track:
    """The flown track of one system id, one sample per GLOBAL_POSITION_INT with a position.

    ``time_s`` is the tlog timestamp (Unix seconds; a simulator's clock when the log was
    re-timed). ``roll_deg`` is ATTITUDE interpolated to those times (NaN if the log has none).
    ``heading_deg`` is the ground course (compass degrees, NaN when unknown).
    """

    sysid: int
    time_s: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    relative_alt_m: np.ndarray
    alt_amsl_m: np.ndarray
    heading_deg: np.ndarray
    groundspeed_mps: np.ndarray
    roll_deg: np.ndarray
    home_lat_deg: float | None = None       # from HOME_POSITION, when the log has one
    home_lon_deg: float | None = None
    home_alt_amsl_m: float | None = None
    # POSITION_TARGET_GLOBAL_INT (what the autopilot is navigating to; a loiter's centre),
    # on its own time base; empty when the log has none
    target_time_s: np.ndarray = field(default_factory=lambda: np.empty(0))
    target_lat_deg: np.ndarray = field(default_factory=lambda: np.empty(0))
    target_lon_deg: np.ndarray = field(default_factory=lambda: np.empty(0))
    # MISSION_CURRENT (the mission item being flown), on its own time base; empty when none
    current_time_s: np.ndarray = field(default_factory=lambda: np.empty(0))
    current_seq: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=int))

    def __len__(self) -> int:
        return len(self.time_s)

    def target_at(self, t_s: float) -> tuple[float, float] | None:
        """(lat_deg, lon_deg) of the last position target sent at or before t_s, if any."""
        k = int(np.searchsorted(self.target_time_s, t_s, side="right")) - 1
        if k < 0:
            return None
        return float(self.target_lat_deg[k]), float(self.target_lon_deg[k])

    def since(self, t_from_s: float, t_to_s: float | None = None) -> "Track":
        """The samples at or after t_from_s (and at or before t_to_s)."""
        k = self.time_s >= t_from_s
        if t_to_s is not None:
            k &= self.time_s <= t_to_s
        return Track(self.sysid, *(a[k] for a in (self.time_s, self.lat_deg, self.lon_deg,
                                                 self.relative_alt_m, self.alt_amsl_m,
                                                 self.heading_deg, self.groundspeed_mps,
                                                 self.roll_deg)),
                     home_lat_deg=self.home_lat_deg, home_lon_deg=self.home_lon_deg,
                     home_alt_amsl_m=self.home_alt_amsl_m, target_time_s=self.target_time_s,
                     target_lat_deg=self.target_lat_deg, target_lon_deg=self.target_lon_deg,
                     current_time_s=self.current_time_s, current_seq=self.current_seq)

    def enu_m(self, lat0_deg: float, lon0_deg: float, *, earth: str = "wgs84") -> tuple[np.ndarray, np.ndarray]:
        """(east_m, north_m) of every sample relative to a reference point, on `earth` (geo)."""
        east = np.empty(len(self.time_s))
        north = np.empty(len(self.time_s))
        for i, (la, lo) in enumerate(zip(self.lat_deg, self.lon_deg)):
            east[i], north[i], _u = geo.geodetic2enu(float(la), float(lo), 0.0,
                                                     lat0_deg, lon0_deg, 0.0, earth=earth)
        return east, north


def read_tlog(path: str | os.PathLike) -> dict[int, Track]:
    """Every vehicle's track in a .tlog, keyed by MAVLink system id.

    Raises FormatError (one line) when the file is missing or holds no MAVLink position.
    """
    path = Path(path)
    if not path.is_file():
        raise FormatError(f"tlog {path}: no such file")
    from pymavlink import mavutil    # imported here: pymavlink is slow to import

    try:
        conn = mavutil.mavlink_connection(str(path), robust_parsing=True)
    except Exception as exc:                          # pymavlink raises bare exceptions
        raise FormatError(f"tlog {path}: cannot be opened as a MAVLink log ({exc})") from None
    pos: dict[int, list[tuple]] = {}
    att: dict[int, list[tuple[float, float]]] = {}
    home: dict[int, tuple[float, float, float]] = {}
    targets: dict[int, list[tuple[float, float, float]]] = {}
    current: dict[int, list[tuple[float, int]]] = {}
    try:
        while True:
            m = conn.recv_match(type=["GLOBAL_POSITION_INT", "ATTITUDE", "HOME_POSITION",
                                      "POSITION_TARGET_GLOBAL_INT", "MISSION_CURRENT"])
            if m is None:
                break
            sysid = m.get_srcSystem()
            t = m.get_type()
            if t == "GLOBAL_POSITION_INT":
                if m.lat == 0 and m.lon == 0:
                    continue                          # no fix yet
                pos.setdefault(sysid, []).append(
                    (m._timestamp, m.lat * 1e-7, m.lon * 1e-7, m.relative_alt * 1e-3,
                     m.alt * 1e-3, m.hdg, m.vx * 0.01, m.vy * 0.01))
            elif t == "ATTITUDE":
                att.setdefault(sysid, []).append((m._timestamp, np.degrees(m.roll)))
            elif t == "MISSION_CURRENT":
                current.setdefault(sysid, []).append((m._timestamp, int(m.seq)))
            elif t == "HOME_POSITION":
                home[sysid] = (m.latitude * 1e-7, m.longitude * 1e-7, m.altitude * 1e-3)
            elif abs(m.lat_int) > 1000 or abs(m.lon_int) > 1000:   # skip "no target" (10, 10)
                targets.setdefault(sysid, []).append((m._timestamp, m.lat_int * 1e-7,
                                                      m.lon_int * 1e-7))
    finally:
        conn.close()
    if not pos:
        raise FormatError(f"tlog {path}: no GLOBAL_POSITION_INT with a position in it")
    tracks = {}
    for sysid, rows in sorted(pos.items()):
        a = np.array(rows, dtype=float)
        hdg = np.where(a[:, 5] == _UNKNOWN_HDG, np.nan, a[:, 5] * 0.01)
        if sysid in att and att[sysid]:
            at = np.array(att[sysid], dtype=float)
            roll = np.interp(a[:, 0], at[:, 0], at[:, 1])
        else:
            roll = np.full(len(a), np.nan)
        h = home.get(sysid, (None, None, None))
        tg = np.array(targets.get(sysid, []), dtype=float).reshape(-1, 3)
        cur = current.get(sysid, [])
        tracks[sysid] = Track(sysid=sysid, time_s=a[:, 0], lat_deg=a[:, 1], lon_deg=a[:, 2],
                              relative_alt_m=a[:, 3], alt_amsl_m=a[:, 4], heading_deg=hdg,
                              groundspeed_mps=np.hypot(a[:, 6], a[:, 7]), roll_deg=roll,
                              home_lat_deg=h[0], home_lon_deg=h[1], home_alt_amsl_m=h[2],
                              target_time_s=tg[:, 0], target_lat_deg=tg[:, 1],
                              target_lon_deg=tg[:, 2],
                              current_time_s=np.array([c[0] for c in cur], dtype=float),
                              current_seq=np.array([c[1] for c in cur], dtype=int))
    return tracks


class TlogWriter:
    """Write a standard .tlog: ``write(packet_bytes, timestamp_us)`` appends one record.

    Records go to a hidden temp file beside ``path``, which replaces ``path`` on ``close()`` (or
    on leaving the ``with`` block), so an existing log is never half-overwritten and a killed run
    leaves no truncated file under the final name. Every record is written whole.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, self._tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp",
                                         dir=self.path.parent)
        self._fh = os.fdopen(fd, "wb")
        self.records = 0

    def write(self, packet: bytes, timestamp_us: int | None = None) -> None:
        if self._fh is None:
            raise ValueError(f"tlog {self.path}: write after close")
        if timestamp_us is None:
            timestamp_us = int(time.time() * 1e6)
        self._fh.write(struct.pack(">Q", int(timestamp_us)) + bytes(packet))
        self.records += 1

    def close(self) -> None:
        if self._fh is None:
            return
        fh, self._fh = self._fh, None
        fh.flush()
        os.fsync(fh.fileno())
        fh.close()
        os.replace(self._tmp, self.path)

    def __enter__(self) -> "TlogWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
