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
- NAV_TAKEOFF keeps no minimum pitch for fixed wing (parse_mavlink_mission_item stores only the
  yaw): p1 is sent as 0, which is what PX4 reads back (missions/storage.py).
- Feasibility (navigator/MissionFeasibility/FeasibilityChecker.cpp): fixed-wing airframes set
  MIS_TKO_LAND_REQ = 2 (ROMFS rc.fw_defaults), so a mission without a valid landing is rejected
  ("Mission rejected: Landing waypoint/pattern required") and MISSION_START is denied. Every
  mission therefore ends in a landing sequence the unlimited loiter never reaches: an approach
  NAV_WAYPOINT then NAV_LAND at the launch point, on the take-off heading. A landing is valid
  when NAV_LAND follows a WAYPOINT (or LOITER_TO_ALT) above it with a glide slope no steeper
  than FW_LND_ANG + 0.1 deg (default 5 deg); the approach is planned at LAND_GLIDE_DEG.
  With the take-off this satisfies MIS_TKO_LAND_REQ 0, 2, 3, 4 and 5; 1 needs only the take-off.
"""

from __future__ import annotations

import math

from convoy_mav.errors import MissionError
from convoy_mav.missions import commands as C
from convoy_mav.missions.landing import LAND_APPROACH_ALT_M, LAND_GLIDE_DEG, LEAVE_ACCEPT_M, landing_route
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
NAV_LAND = C.NAV_LAND

LAND_ANGLE_MAX_DEG = 5.0        # FW_LND_ANG default (fw_mode_manager_params.c)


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


def landing_points(f) -> tuple[tuple[float, float], tuple[float, float]]:
    """(approach, touchdown) in ENU metres: touchdown at the launch point, the approach
    LAND_APPROACH_ALT_M / tan(LAND_GLIDE_DEG) behind it so the landing runs along the take-off
    heading (into the wind the aircraft were launched into)."""
    hdg = math.radians(f.takeoff_heading_deg)
    d = LAND_APPROACH_ALT_M / math.tan(math.radians(LAND_GLIDE_DEG))
    le, ln = f.launch
    return (le - d * math.sin(hdg), ln - d * math.cos(hdg)), (le, ln)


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
        # p1 0: PX4 fixed-wing has no minimum take-off pitch in a mission item (not stored)
        where["takeoff"] = add(command=C.NAV_TAKEOFF, frame=rel, param1=0.0,
                               param4=NAN, x=x, y=y, z=C.q(opts.takeoff_alt_m))
    where["speed"] = add(command=C.DO_CHANGE_SPEED, frame=FRAME_MISSION, param1=0.0,
                         param2=C.q(ap.airspeed_mps), param3=-1.0)
    x, y = C.enu_to_e7(plan, *f.arrive)
    where["staging_arrive"] = add(command=C.NAV_WAYPOINT, frame=rel, param4=NAN, x=x, y=y,
                                  z=C.q(f.transit_alt_m))
    x, y = C.enu_to_e7(plan, *f.staging_command_center)
    if timing == "mission":
        where["staging"] = add(command=C.NAV_LOITER_TIME, frame=rel, param1=C.q(f.hold_time_s, 0.1),
                               param2=1.0, param3=sign * f.staging_cmd_radius_m, param4=1.0,
                               x=x, y=y, z=C.q(f.transit_alt_m))
    else:
        where["staging"] = add(command=C.NAV_LOITER_UNLIM, frame=rel, param3=sign * f.staging_cmd_radius_m,
                               param4=NAN, x=x, y=y, z=C.q(f.transit_alt_m))
    x, y = C.enu_to_e7(plan, *f.join)
    where["join"] = add(command=C.NAV_WAYPOINT, frame=rel, param4=NAN, x=x, y=y, z=C.q(f.circle_alt_m))
    x, y = C.enu_to_e7(plan, *f.circle_command_center)
    where["circle"] = add(command=C.NAV_LOITER_UNLIM, frame=rel, param3=sign * f.circle_cmd_radius_m,
                          param4=NAN, x=x, y=y, z=C.q(f.circle_alt_m))
    # the landing PX4's feasibility check demands; never reached by itself (the loiter above is
    # unlimited): `convoy-mav land` makes the first item after the loiter current
    # (MISSION_SET_CURRENT), the way home at the aircraft's own layer (missions/landing.py)
    route = landing_route(plan, f)
    x, y = C.enu_to_e7(plan, *route.leave)
    add(command=C.NAV_WAYPOINT, frame=rel, param2=LEAVE_ACCEPT_M, param4=NAN, x=x, y=y, z=C.q(f.circle_alt_m))
    x, y = C.enu_to_e7(plan, *route.transit)
    add(command=C.NAV_WAYPOINT, frame=rel, param4=NAN, x=x, y=y, z=C.q(route.layer_m))
    x, y = C.enu_to_e7(plan, *route.entry)
    add(command=C.NAV_WAYPOINT, frame=rel, param4=NAN, x=x, y=y, z=C.q(route.layer_m))
    (ae, an), (le, ln) = landing_points(f)
    x, y = C.enu_to_e7(plan, ae, an)
    where["land_approach"] = add(command=C.NAV_WAYPOINT, frame=rel, param4=NAN, x=x, y=y,
                                 z=C.q(LAND_APPROACH_ALT_M))
    x, y = C.enu_to_e7(plan, le, ln)
    where["land"] = add(command=C.NAV_LAND, frame=rel, param4=NAN, x=x, y=y, z=0.0)
    if not items[0].current:
        raise MissionError(f"{ap.name}: first item must be current")
    return items, where
