"""PX4's mission feasibility check, as the fake PX4 runs it on every new mission.

Reproduced from PX4 src/modules/navigator/MissionFeasibility/FeasibilityChecker.cpp (PX4 main of
2026-03-02, 02e73e3b) for a fixed-wing vehicle: checkTakeoff, checkLandPatternValidity,
checkFixedWindLandApproach and checkTakeoffLandAvailable (MIS_TKO_LAND_REQ). The STATUSTEXT
wording is PX4's mavlink_log text. A rejected mission stays stored (it reads back as uploaded),
but PX4 will not fly it: MAV_CMD_MISSION_START is answered DENIED with "Mission start denied! No
valid mission" (Commander.cpp). Checked against PX4 SITL in sitl_tests/px4.
"""

from __future__ import annotations

import math
import struct

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from convoy_mav import geo

_POSITIONAL = frozenset({16, 17, 18, 19, 21, 22, 31, 84, 85})
_CMD_WAYPOINT, _CMD_LAND, _CMD_TAKEOFF, _CMD_LOITER_TO_ALT, _CMD_DO_LAND_START = 16, 21, 22, 31, 189
_ABSOLUTE_FRAMES = (0, 5)

LANDING_REQUIRED = "Mission rejected: Landing waypoint/pattern required."

# PX4 reports a rejected mission as an EVENT (its navigator has no STATUSTEXT publisher for it):
# the STATUSTEXT-style text above -> PX4's event name (FeasibilityChecker.cpp events::ID(...))
EVENT_NAMES = {
    "Mission rejected: Landing waypoint/pattern required.": "navigator_mis_land_missing",
    "Mission rejected: Takeoff waypoint required.": "navigator_mis_takeoff_missing",
    "Mission rejected: Takeoff or Landing item missing.": "navigator_mis_takeoff_or_land_missing",
    "Mission rejected: Add Landing item or remove Takeoff.": "navigator_mis_add_land_or_rm_to",
    "Mission rejected: Add Takeoff item or remove Landing.": "navigator_mis_add_to_or_rm_land",
    "Mission rejected: takeoff not first waypoint item": "navigator_mis_takeoff_not_first",
    "Mission rejected: Takeoff altitude below home altitude!": "navigator_mis_takeoff_too_low",
    "Mission rejected: starts with landing": "navigator_mis_starts_w_landing",
    "Mission rejected: starts with land waypoint.": "navigator_mis_starts_w_landing2",
    "Mission rejected: more than one land start.": "navigator_mis_multiple_land",
    "Mission rejected: invalid land start.": "navigator_mis_invalid_land",
    "Mission rejected: the approach waypoint must be above the landing point.":
        "navigator_mis_approach_wp_below_land",
    "Mission rejected: the landing point must be outside the orbit radius.":
        "navigator_mis_land_wp_inside_orbit_radius",
    "Mission rejected: unsupported landing approach entrance waypoint type. Only ORBIT_TO_ALT or WAYPOINT allowed.":
        "navigator_mis_unsupported_landing_approach_wp",
}
START_DENIED_EVENT = "commander_mission_start_denied_no_mission"


def event_id(name: str) -> int:
    """PX4's events::ID(name) (px4_platform_common/events.h): component 1, FNV-1a 32 of the name."""
    h = 0x811C9DC5
    for b in name.encode():
        h = ((h ^ b) * 0x01000193) & 0xFFFFFFFF
    return (1 << 24) | (h & 0xFFFFFF)


class EventMessage(mavlink.MAVLink_message):
    """MAVLink EVENT (410, common.xml; pymavlink 2.4 has no class for it). crc_extra 160, payload
    id u32, event_time_boot_ms u32, sequence u16, destination_component u8, destination_system
    u8, log_levels u8, arguments u8[40]."""

    id = 410
    msgname = "EVENT"
    fieldnames = ["destination_component", "destination_system", "id", "event_time_boot_ms",
                  "sequence", "log_levels", "arguments"]
    crc_extra = 160
    unpacker = struct.Struct("<IIHBBB40s")

    def __init__(self, event_id_: int, time_boot_ms: int, sequence: int, log_levels: int,
                 arguments: bytes = b""):
        mavlink.MAVLink_message.__init__(self, 410, "EVENT")
        self._fieldnames = EventMessage.fieldnames
        self._instance_field, self._instance_offset = None, -1
        self.destination_component, self.destination_system = 0, 0
        self.event_id, self.event_time_boot_ms, self.sequence = event_id_, time_boot_ms, sequence
        self.log_levels, self.arguments = log_levels, arguments.ljust(40, b"\0")[:40]

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        payload = self.unpacker.pack(self.event_id, self.event_time_boot_ms, self.sequence, 0, 0,
                                     self.log_levels, self.arguments)
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)


def rejection_events(text: str, time_boot_ms: int, first_seq: int) -> list[EventMessage]:
    """What PX4 sends when its check refuses a mission: the checker's EVENT, then commander's
    health report that no valid mission is available (check_modes_mission)."""
    out = []
    ev = event_for(text, time_boot_ms, first_seq)
    if ev is not None:
        out.append(ev)
    out.append(EventMessage(event_id("check_modes_mission"), time_boot_ms & 0xFFFFFFFF,
                            (first_seq + len(out)) & 0xFFFF, (6 << 4) | 3, bytes([1, 3])))
    return out


def event_for(text: str, time_boot_ms: int, sequence: int) -> EventMessage | None:
    """The EVENT PX4 sends with `text` (log level error 3, internal info 6), None if unknown."""
    name = EVENT_NAMES.get(text) or (START_DENIED_EVENT if text.startswith("Mission start denied") else None)
    if name is None:
        return None
    return EventMessage(event_id(name), time_boot_ms & 0xFFFFFFFF, sequence & 0xFFFF, (6 << 4) | 3)


def _alt_amsl(it, home_alt_amsl_m: float) -> float:
    return it.z if it.frame in _ABSOLUTE_FRAMES else it.z + home_alt_amsl_m


def _dist_m(a, b) -> float:
    return geo.distance_m(a.x / 1e7, a.y / 1e7, b.x / 1e7, b.y / 1e7)


def check(items, params: dict[str, float], *, home_alt_amsl_m: float = 0.0, landed: bool = True
          ) -> str | None:
    """None if PX4 accepts the mission `items` (WireItem-like: command, frame, param1..4, x, y, z),
    else the STATUSTEXT PX4 sends when it rejects it (the first failing check)."""
    req = int(params.get("MIS_TKO_LAND_REQ", 0))
    land_ang_deg = float(params.get("FW_LND_ANG", 5.0))
    has_takeoff = False
    found_position = False
    approach_index = -1
    land_start_index = -1
    prev = None
    for i, it in enumerate(items):
        c = it.command
        if i == 0 and c == _CMD_LAND and landed:
            return "Mission rejected: starts with landing"
        if c == _CMD_TAKEOFF:
            alt = it.z if it.frame not in _ABSOLUTE_FRAMES else it.z - home_alt_amsl_m
            if alt < 1.1920929e-07:
                return "Mission rejected: Takeoff altitude below home altitude!"
            has_takeoff = True
            if found_position:
                return "Mission rejected: takeoff not first waypoint item"
        if c in _POSITIONAL:
            found_position = True
        if c == _CMD_DO_LAND_START:
            if land_start_index >= 0:
                return "Mission rejected: more than one land start."
            land_start_index = i
        if c == _CMD_LAND:
            if i == 0:
                return "Mission rejected: starts with land waypoint."
            approach_index = i - 1
            if prev is not None and prev.command in _POSITIONAL:
                rel = _alt_amsl(prev, home_alt_amsl_m) - _alt_amsl(it, home_alt_amsl_m)
                if rel < 1.1920929e-07:
                    return "Mission rejected: the approach waypoint must be above the landing point."
                if prev.command == _CMD_LOITER_TO_ALT:
                    d, r = _dist_m(prev, it), abs(prev.param2)
                    if d <= r:
                        return "Mission rejected: the landing point must be outside the orbit radius."
                    length = math.sqrt(d * d - r * r)
                elif prev.command == _CMD_WAYPOINT:
                    length = _dist_m(prev, it)
                else:
                    return ("Mission rejected: unsupported landing approach entrance waypoint type. "
                            "Only ORBIT_TO_ALT or WAYPOINT allowed.")
                if length <= 0 or rel / length > math.tan(math.radians(land_ang_deg + 0.1)):
                    return (f"Mission rejected: the landing glide slope is steeper than the vehicle "
                            f"setting of {int(land_ang_deg)}.{int((land_ang_deg % 1) * 10)} degrees.")
        prev = it
    if items and land_start_index >= 0 and land_start_index > approach_index:
        return "Mission rejected: invalid land start."
    landing_valid = approach_index >= 0
    if req == 1 and not has_takeoff:
        return "Mission rejected: Takeoff waypoint required."
    if req == 2 and not landing_valid:
        return LANDING_REQUIRED
    if req == 3 and not (has_takeoff and landing_valid):
        return "Mission rejected: Takeoff or Landing item missing."
    if req == 4 or (req == 5 and landed):
        if has_takeoff and not landing_valid:
            return "Mission rejected: Add Landing item or remove Takeoff."
        if landing_valid and not has_takeoff:
            return "Mission rejected: Add Takeoff item or remove Landing."
    if req == 5 and not landed and not landing_valid:
        return "Mission rejected: Landing waypoint/pattern required."
    return None
