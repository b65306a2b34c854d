"""PX4 fixed-wing dialect: a timed Flight -> MISSION_ITEM_INT list, and what PX4 refuses.

Facts used (PX4 mavlink_mission.cpp parse_mavlink_mission_item, mission_block.cpp, navigator
feasibility checks; see ../shared/reference/mavlink-facts.md):
- No home slot: item 0 is the first real item.
- NAV_LOITER_UNLIM / LOITER_TIME p3 = loiter radius, its sign the direction (+ clockwise,
  - counter-clockwise, loiter_direction_counter_clockwise = radius < 0); stored as a float.
- NAV_LOITER_TURNS is not supported (upload fails with MAV_MISSION_UNSUPPORTED): the staging hold
  is LOITER_TIME p1 seconds, p2 = 1 (heading required) and p4 = 1 (xtrack): after the time PX4
  leaves on the tangent toward the next waypoint (it enforces the heading when that waypoint is
  more than 1.2 R away, which the leg length guarantees). p1 is set to expire half a staging lap
  before the exit point, so the exit is the tangent point E whatever the exact start of the timer.
- DO_* items only in frame 2 (MAV_FRAME_MISSION); no terrain frame, no local frames.
- NAV_DELAY is never used (its time-of-day form waits a day when late).
- DO_CHANGE_SPEED p2 > 0 becomes the cruise speed; p1 = 0 (airspeed), p3 = -1.
"""

from __future__ import annotations

import math

from convoy_mav.errors import MissionError
from convoy_mav.missions import commands as C
from convoy_mav.missions.items import FRAME_GLOBAL_RELATIVE_ALT_INT, FRAME_MISSION, MissionItem

NAME = "px4"
HOME_SEQ = None
NAV_TAKEOFF = C.NAV_TAKEOFF
FRAMES_NAV = {0, 3, 5, 6}
FRAMES_DO = {2}
COMMANDS = {C.NAV_WAYPOINT, C.NAV_LOITER_UNLIM, C.NAV_LOITER_TIME, C.NAV_TAKEOFF, C.NAV_LOITER_TO_ALT,
            C.DO_CHANGE_SPEED, 20, 21, 177, 183}
NAN = float("nan")
command_name = C.command_name


def has_position(command: int) -> bool:
    return command in C.POSITIONAL


def commanded_radius_m(radius_m: float) -> float:
    """PX4 stores the radius as a float: rounded up to 1 cm only so files carry it exactly."""
    return math.ceil(radius_m * 100.0 - 1e-6) / 100.0


def check_item(it: MissionItem, where: str) -> None:
    """MissionError for what PX4 refuses (MAV_MISSION_UNSUPPORTED / _FRAME) or flies differently."""
    if it.command == C.NAV_LOITER_TURNS:
        raise MissionError(f"{where}: PX4 does not support NAV_LOITER_TURNS (MAV_MISSION_UNSUPPORTED); "
                           "expected NAV_LOITER_TIME")
    if it.command == C.NAV_DELAY and it.param1 < 0:
        raise MissionError(f"{where}: NAV_DELAY time-of-day form waits a day when reached late")
    if it.command not in COMMANDS:
        raise MissionError(f"{where}: command {it.command} is not flown by PX4 fixed-wing here; "
                           f"expected one of {sorted(COMMANDS)}")
    frames = FRAMES_NAV if has_position(it.command) else FRAMES_DO
    if it.frame not in frames:
        raise MissionError(f"{where}: frame {it.frame} not accepted by PX4 for this command; expected one of "
                           f"{sorted(frames)}")
    if not has_position(it.command) and (it.x or it.y):
        raise MissionError(f"{where}: a frame-2 item must not carry a position (x={it.x}, y={it.y})")


def build(plan, ap, f, opts, *, timing: str = "mission") -> tuple[list[MissionItem], dict]:
    """Items for one aircraft and the seq of each timeline event ({"join": seq, ...})."""
    sign = 1.0 if ap.direction == "cw" else -1.0           # p3: + clockwise
    rel = FRAME_GLOBAL_RELATIVE_ALT_INT
    items: list[MissionItem] = []
    where: dict[str, int] = {}

    def add(**kw):
        items.append(MissionItem(seq=len(items), current=1 if not items else 0, **kw))
        return len(items) - 1

    if opts.takeoff:
        x, y = C.enu_to_e7(plan, *f.takeoff_point)
        where["takeoff"] = add(command=C.NAV_TAKEOFF, frame=rel, param1=C.q(opts.takeoff_pitch_deg),
                               param4=NAN, x=x, y=y, z=C.q(opts.takeoff_alt_m))
    where["speed"] = add(command=C.DO_CHANGE_SPEED, frame=FRAME_MISSION, param1=0.0,
                         param2=C.q(ap.airspeed_mps), param3=-1.0)
    x, y = C.enu_to_e7(plan, *f.arrive)
    where["staging_arrive"] = add(command=C.NAV_WAYPOINT, frame=rel, param4=NAN, x=x, y=y,
                                  z=C.q(f.transit_alt_m))
    x, y = C.enu_to_e7(plan, *f.staging_center)
    if timing == "mission":
        where["staging"] = add(command=C.NAV_LOITER_TIME, frame=rel, param1=C.q(f.hold_time_s, 0.1),
                               param2=1.0, param3=sign * f.staging_cmd_radius_m, param4=1.0,
                               x=x, y=y, z=C.q(f.transit_alt_m))
    else:
        where["staging"] = add(command=C.NAV_LOITER_UNLIM, frame=rel, param3=sign * f.staging_cmd_radius_m,
                               param4=NAN, x=x, y=y, z=C.q(f.transit_alt_m))
    x, y = C.enu_to_e7(plan, *f.join)
    where["join"] = add(command=C.NAV_WAYPOINT, frame=rel, param4=NAN, x=x, y=y, z=C.q(f.circle_alt_m))
    x, y = C.enu_to_e7(plan, *f.circle_center)
    where["circle"] = add(command=C.NAV_LOITER_UNLIM, frame=rel, param3=sign * f.circle_cmd_radius_m,
                          param4=NAN, x=x, y=y, z=C.q(f.circle_alt_m))
    if not items[0].current:
        raise MissionError(f"{ap.name}: first item must be current")
    return items, where
