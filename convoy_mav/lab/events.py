"""What a flight did when, read from a .tlog: arming, mode changes, mission progress, airspeed.

Used to compare a real autopilot's flight (a SITL fixture) with the fake vehicles' flight of the
same mission. Times are the .tlog's timestamps in seconds (the dry run's recorder stamps them on
each vehicle's own clock, time_boot_ms).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

ARDUPLANE_MODES = {0: "MANUAL", 10: "AUTO", 11: "RTL", 12: "LOITER", 15: "GUIDED"}


@dataclass
class FlightEvents:
    sysid: int
    armed_s: float | None = None                     # first HEARTBEAT with the armed flag
    modes: list[tuple[float, int]] = field(default_factory=list)      # (t, custom_mode) on change
    current: list[tuple[float, int]] = field(default_factory=list)    # (t, MISSION_CURRENT seq) on change
    airspeed: list[tuple[float, float]] = field(default_factory=list)  # (t, VFR_HUD airspeed m/s)
    groundspeed: list[tuple[float, float]] = field(default_factory=list)
    reached: list[tuple[float, int]] = field(default_factory=list)     # (t, MISSION_ITEM_REACHED seq)
    acks: list[tuple[float, int, int]] = field(default_factory=list)   # (t, COMMAND_ACK command, result)
    boot_offset_s: float | None = None               # tlog time - time_boot_ms / 1000

    def mode_at(self, custom_mode: int) -> float | None:
        """When the vehicle first reported this mode (after having been in another)."""
        for i, (t, m) in enumerate(self.modes):
            if m == custom_mode and i > 0:
                return t
        return None

    def ack_s(self, command: int) -> float | None:
        """When the vehicle first accepted `command` (COMMAND_ACK MAV_RESULT_ACCEPTED)."""
        return next((t for t, c, r in self.acks if c == command and r == 0), None)

    def reached_after_s(self, t0: float) -> dict[int, float]:
        """{seq: seconds after t0 of its first MISSION_ITEM_REACHED at or after t0}."""
        out: dict[int, float] = {}
        for t, seq in self.reached:
            if t >= t0:
                out.setdefault(seq, t - t0)
        return out

    def seq_start_s(self, seq: int) -> float | None:
        """When mission item `seq` first became current."""
        return next((t for t, s in self.current if s == seq), None)


def read_events(path: str | Path) -> dict[int, FlightEvents]:
    """FlightEvents per system id from a .tlog (pymavlink's reader)."""
    out: dict[int, FlightEvents] = {}
    mlog = mavutil.mavlink_connection(str(path), notimestamps=False)
    try:
        while True:
            m = mlog.recv_match(type=["HEARTBEAT", "MISSION_CURRENT", "VFR_HUD", "GLOBAL_POSITION_INT",
                                      "MISSION_ITEM_REACHED", "COMMAND_ACK"])
            if m is None:
                break
            src = m.get_srcSystem()
            if m.get_type() == "HEARTBEAT" and m.type == 6:     # a ground station
                continue
            ev = out.setdefault(src, FlightEvents(src))
            t = m._timestamp
            typ = m.get_type()
            if typ == "HEARTBEAT":
                if ev.armed_s is None and m.base_mode & 128:
                    ev.armed_s = t
                if not ev.modes or ev.modes[-1][1] != m.custom_mode:
                    ev.modes.append((t, m.custom_mode))
            elif typ == "MISSION_CURRENT":
                if not ev.current or ev.current[-1][1] != m.seq:
                    ev.current.append((t, m.seq))
            elif typ == "VFR_HUD":
                ev.airspeed.append((t, float(m.airspeed)))
                ev.groundspeed.append((t, float(m.groundspeed)))
            elif typ == "MISSION_ITEM_REACHED":
                ev.reached.append((t, int(m.seq)))
            elif typ == "COMMAND_ACK":
                ev.acks.append((t, int(m.command), int(m.result)))
            elif typ == "GLOBAL_POSITION_INT" and ev.boot_offset_s is None:
                ev.boot_offset_s = t - m.time_boot_ms / 1000.0
    finally:
        mlog.close()
    return out
