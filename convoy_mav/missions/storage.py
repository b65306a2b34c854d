"""What each autopilot keeps of an uploaded mission item, as data: the storage rules.

A verifying download compares what was sent, put through its autopilot's rules (`stored_view`),
with what came back. A field an autopilot is known to drop, round or rewrite is compared as the
autopilot stores it; every other field must come back as sent (within float32 tolerance), so a
change in the autopilot's storage is still a verification failure.

Rules per dialect: {MAV_CMD: (rule for param1, param2, param3, param4)}; a command not listed
keeps its four parameters. The fake vehicles (convoy_mav/sim) store items through the same
tables, and sitl_tests/px4 checks the PX4 table against missions read back from PX4's own SITL.

Rule names (v: the value sent, NaN-safe):
  keep      stored as sent
  drop      not stored: reads back 0
  u8        whole number 0..255 (abs, truncated)
  u16       whole number 0..65535 (abs, truncated)
  su16      sign kept, magnitude as u16
  radius8   ArduPilot LOITER_TURNS radius byte: whole metres up to 255, 10 m steps above (<= 2550)
  sign      only the sign survives: -1 if v < 0 else +1
  flag      a boolean: 1 if v > 0 else 0
  yaw360    degrees through radians and PX4's wrap_2pi: [0, 360) (NaN stays NaN)

Sources (read in the autopilots' code):
- PX4 src/modules/mavlink/mavlink_mission.cpp, parse_mavlink_mission_item and
  format_mavlink_mission_item (PX4 main of 2026-03-02, 02e73e3b): NAV_TAKEOFF keeps only the yaw
  (no pitch: param1 reads back 0), NAV_WAYPOINT has no pass-by radius (param3), LOITER_TIME keeps
  force_heading and xtrack as booleans, LOITER_TO_ALT the same plus no param3, yaws are wrapped.
  Frames: an item sent as MISSION_ITEM_INT comes back in the _INT frame it was sent in (3 <-> 6,
  0 <-> 5 are the same datum; `MissionItem.same_as` treats them so). Measured on PX4 SITL:
  sitl_tests/data/px4/.
- ArduPilot AP_Mission.cpp mavlink_int_to_mission_cmd / mission_cmd_to_mavlink_int (15-byte
  command storage): seq 0 is the autopilot's own home, frame 6 comes back as 3 (5 as 0), DO_
  items lose their frame, LOITER_TURNS keeps a heading flag and an 8-bit radius.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from convoy_mav.missions.items import MissionItem

MAV_CMD_NAV_LAST = 95            # commands above this are DO_ / CONDITION_ (no position)
FRAME_ANY = -1                   # the autopilot does not keep a frame for this item

K, D = "keep", "drop"


@dataclass(frozen=True)
class StorageRules:
    """One autopilot's storage habits."""

    name: str
    params: dict[int, tuple[str, str, str, str]]
    home_seq: int | None          # seq whose read-back is the autopilot's home, not the upload
    frames: dict[int, int]        # frame rewrites on read-back (NAV items)
    do_frame_kept: bool           # False: DO_ items read back without a meaningful frame


PX4 = StorageRules(
    name="px4",
    params={
        16: (K, K, D, "yaw360"),              # WAYPOINT: hold time, acceptance radius, yaw
        17: (D, D, K, "yaw360"),              # LOITER_UNLIM: radius (sign = direction), yaw
        19: (K, "flag", K, "flag"),           # LOITER_TIME: s, force_heading, radius, xtrack
        21: (D, K, D, "yaw360"),              # LAND: precision-land mode, yaw
        22: (D, D, D, "yaw360"),              # TAKEOFF: yaw only (no minimum pitch)
        31: ("flag", K, D, "flag"),           # LOITER_TO_ALT: force_heading, radius, xtrack
    },
    home_seq=None,
    frames={},
    do_frame_kept=True,
)

ARDUPILOT = StorageRules(
    name="ardupilot",
    params={
        16: (D, "u8", "u8", D),               # Plane: acceptance and pass-by radius, one byte each
        17: (D, D, "su16", D),
        18: ("u8", D, "radius8", "flag"),     # turns byte, radius byte, heading-required flag
        19: ("u16", D, "sign", "flag"),       # "no room for radius": only the direction
        31: (D, "su16", D, "flag"),
        20: (D, D, D, D), 189: (D, D, D, D), 191: (D, D, D, D),
        21: ("u16", D, D, "sign"),
        22: ("u16", D, D, D),
    },
    home_seq=0,
    frames={6: 3, 5: 0},
    do_frame_kept=False,
)

# a vehicle that keeps items exactly as sent (MAVSDK's mission_raw_server, MAV_AUTOPILOT_GENERIC)
GENERIC = StorageRules(name="generic", params={}, home_seq=None, frames={}, do_frame_kept=True)

RULES = {"px4": PX4, "ardupilot": ARDUPILOT, "generic": GENERIC}


def _u16(v: float) -> float:
    return 0.0 if math.isnan(v) else float(min(65535, int(abs(v))))


def _apply(rule: str, v: float) -> float:
    if rule == K:
        return v
    if rule == D:
        return 0.0
    if rule == "u8":
        return min(255.0, _u16(v))
    if rule == "u16":
        return _u16(v)
    if rule == "su16":
        return (-1.0 if v < 0 else 1.0) * _u16(v)
    if rule == "radius8":
        r = 0.0 if math.isnan(v) else abs(v)
        r = float(int(r)) if r <= 255 else float(min(255, int(r * 0.1)) * 10)
        return -r if v < 0 else r
    if rule == "sign":
        return -1.0 if v < 0 else 1.0
    if rule == "flag":
        return 1.0 if v > 0 else 0.0
    if rule == "yaw360":
        if not math.isfinite(v):
            return v
        w = math.radians(v) % (2.0 * math.pi)
        return math.degrees(w)
    raise ValueError(f"storage rule {rule!r}")


def rules_for(autopilot: str) -> StorageRules:
    try:
        return RULES[autopilot]
    except KeyError:
        raise ValueError(f"autopilot {autopilot!r}; expected one of {', '.join(sorted(RULES))}") from None


def stored_params(autopilot: str, command: int, params: tuple[float, float, float, float]
                  ) -> tuple[float, float, float, float]:
    """The four parameters as `autopilot` hands them back for `command`."""
    rule = rules_for(autopilot).params.get(command)
    if rule is None:
        return tuple(params)  # type: ignore[return-value]
    return tuple(_apply(r, v) for r, v in zip(rule, params))  # type: ignore[return-value]


def stored_view(autopilot: str, it: MissionItem) -> MissionItem:
    """`it` as `autopilot` stores and hands it back (params, frame); used to verify uploads."""
    r = rules_for(autopilot)
    p1, p2, p3, p4 = stored_params(autopilot, it.command, it.params)
    if it.command > MAV_CMD_NAV_LAST:
        frame = it.frame if r.do_frame_kept else FRAME_ANY
    else:
        frame = r.frames.get(it.frame, it.frame)
    return replace(it, param1=p1, param2=p2, param3=p3, param4=p4, frame=frame)


def known_differences(autopilot: str, command: int) -> list[str]:
    """Human-readable list of what `autopilot` changes in `command` (for reports and docs)."""
    rule = rules_for(autopilot).params.get(command, (K, K, K, K))
    return [f"param{i + 1} {r}" for i, r in enumerate(rule) if r != K]
