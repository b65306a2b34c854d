"""PX4 events (MAVLink EVENT, id 410) that explain a refused mission or command, by name.

PX4 reports its mission feasibility check only as events (navigator's FeasibilityChecker has no
STATUSTEXT publisher: its mavlink_log calls go to the console), so a ground station that wants
the vehicle's own words must read EVENT. pymavlink 2.4 has no EVENT definition: the Link hands
over the raw payload (MAVLink_unknown) and `decode` reads it: id uint32, event_time_boot_ms
uint32, sequence uint16, destination_component, destination_system, log_levels uint8,
arguments uint8[40] (common.xml field order by size).

An event id is (1 << 24) | (FNV-1a 32 of its name & 0xffffff) (px4_platform_common/events.h
`events::ID`); the messages below are PX4's own (build/px4_sitl_default/events/all_events.json,
PX4 main of 2026-03-02). Events not listed are not decoded (PX4 sends many health-report events
that say nothing about a mission: "No manual control input" and the like).
"""

from __future__ import annotations

import struct

_MESSAGES = {
    "navigator_mis_land_missing": "Mission rejected: Landing waypoint/pattern required",
    "feasibility_mis_in_air_landing_req": "Mission rejected: Landing waypoint/pattern required",
    "navigator_mis_takeoff_missing": "Mission rejected: Takeoff waypoint required",
    "navigator_mis_takeoff_or_land_missing": "Mission rejected: Takeoff or Landing item missing",
    "navigator_mis_add_land_or_rm_to": "Mission rejected: Add Landing item or remove Takeoff",
    "navigator_mis_add_to_or_rm_land": "Mission rejected: Add Takeoff item or remove Landing",
    "navigator_mis_takeoff_not_first": "Mission rejected: takeoff is not the first waypoint item",
    "navigator_mis_takeoff_too_low": "Mission rejected: takeoff altitude too low!",
    "navigator_mis_starts_w_landing": "Mission rejected: starts with landing",
    "navigator_mis_starts_w_landing2": "Mission rejected: starts with landing",
    "navigator_mis_multiple_land": "Mission rejected: more than one land start commands",
    "navigator_mis_invalid_land": "Mission rejected: invalid land start",
    "navigator_mis_land_before_rtl": "Mission rejected: land start item before RTL item is not possible",
    "navigator_mis_approach_wp_below_land": "Mission rejected: the approach waypoint must be above the landing point",
    "navigator_mis_land_wp_inside_orbit_radius": "Mission rejected: the landing point must be outside the orbit radius",
    "navigator_mis_unsupported_landing_approach_wp": ("Mission rejected: unsupported landing approach entrance "
                                                      "waypoint type. Only ORBIT_TO_ALT or WAYPOINT allowed"),
    "navigator_mis_glide_slope_too_steep": ("Mission rejected: the landing glide slope is steeper than the "
                                            "vehicle setting of {0}.{1} degrees"),
    "navigator_mis_unsup_cmd": "Mission rejected: item {0}: unsupported command: {1}",
    "navigator_mis_no_home_rel_alt": "Mission rejected: No home position, waypoint {0} uses relative altitude",
    "navigator_mis_vtol_items": "Mission rejected: Mission contains VTOL items but vehicle is not a VTOL",
    "navigator_mis_no_pos_lock": "Not yet ready for mission, no position lock",
    "navigator_mis_geofence_violation": "Geofence violation for waypoint {0}",
    "commander_mission_start_denied_no_mission": "Mission start denied! No valid mission",
    # commander's health report after a refused mission (arguments: mode group, level)
    "check_modes_mission": "No valid mission available",
}
# argument layouts (struct formats, little-endian) of the events above that take arguments
_ARGS = {"navigator_mis_glide_slope_too_steep": "<BB", "navigator_mis_unsup_cmd": "<HH",
         "navigator_mis_no_home_rel_alt": "<h", "navigator_mis_geofence_violation": "<h"}

EVENT_MSG_ID = 410


def event_id(name: str) -> int:
    """PX4's events::ID(name): autopilot component (1) in the top byte, FNV-1a 32 below."""
    h = 0x811C9DC5
    for b in name.encode():
        h = ((h ^ b) * 0x01000193) & 0xFFFFFFFF
    return (1 << 24) | (h & 0xFFFFFF)


_BY_ID = {event_id(n): n for n in _MESSAGES}


def decode(payload: bytes) -> tuple[int, str] | None:
    """(log level 0 emergency .. 7 debug, text) from an EVENT payload, or None if too short."""
    if len(payload) < 4:
        return None
    payload = payload + bytes(max(0, 53 - len(payload)))     # MAVLink 2 trims trailing zeros
    eid, _t_ms, _seq, _dc, _ds, levels, args = struct.unpack("<IIHBBB40s", payload[:53])
    name = _BY_ID.get(eid)
    level = levels & 0x0F                                     # external log level
    if name is None:
        return None
    text = _MESSAGES[name]
    fmt = _ARGS.get(name)
    if fmt:
        text = text.format(*struct.unpack(fmt, args[:struct.calcsize(fmt)]))
    return level, text
