"""ArduPilot (ArduPlane) dialect: a timed Flight -> MISSION_ITEM_INT list, and what ArduPlane refuses.

Facts used (checked in ArduPilot source, see ../shared/reference/mavlink-facts.md):
- seq 0 is the home slot (AP_MISSION_FIRST_REAL_COMMAND = 1); a placeholder must be uploaded.
  We write the launch position there, frame 0 (AMSL), as Mission Planner's home line does.
- NAV_LOITER_UNLIM p3 = radius, + clockwise / - counter-clockwise; stored as a 16-bit whole
  number of metres, so the radius is commanded in whole metres and timed with that radius.
- LOITER_TURNS (staging hold): p1 whole turns (one byte), p3 signed radius stored in whole metres
  up to 255 m, tens of metres above (flag), at most 2550 m; p4 xtrack = 1 so the leg after the
  loiter is tracked from the exit point. verify_loiter_turns counts turns once the circle is
  reached, then verify_loiter_heading waits until the course points at the next waypoint: the
  exit is the tangent point E. (LOITER_TIME is not used: ArduPlane flies it at WP_LOITER_RAD.)
- NAV_DELAY is never used: ArduPlane skips it while armed, and its time-of-day form waits a day.
- DO_CHANGE_SPEED p1 = 0 (airspeed), p2 m/s (accepted within AIRSPEED_MIN..MAX), p3 = -1.
- Frames accepted: 0, 2 (DO items; on a NAV item ArduPlane would read it as absolute), 3, 5, 6,
  10/11 (terrain builds). convoy-mav writes 6 for positions and 2 for DO items.
- The way home (missions/landing.py), after the protection loiter (NAV_LOITER_UNLIM, never left
  by itself): DO_LAND_START, a leave point just outside the circle, waypoints at the aircraft's own layer, the final approach fix
  and NAV_LAND at the launch point. The ground lands it with the command MAV_CMD_DO_LAND_START:
  ArduPlane GCS_MAVLINK_Plane::handle_command_int_packet calls AP_Mission::
  jump_to_landing_sequence (the DO_LAND_START item nearest the aircraft made current, "Landing
  sequence start") and sets mode AUTO; ACCEPTED, or FAILED ("Unable to start landing sequence")
  when the mission has none. DO_LAND_START keeps a location (AP_Mission::stored_in_location),
  used to pick the nearest one; it carries the first waypoint's, in frame 6.
"""

from __future__ import annotations

import math

from convoy_mav.errors import MissionError
from convoy_mav.missions import commands as C
from convoy_mav.missions.landing import LAND_APPROACH_ALT_M, LEAVE_ACCEPT_M, landing_route
from convoy_mav.missions.items import (FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT_INT, FRAME_MISSION,
                                       MissionItem, deg_to_e7)

NAME = "ardupilot"
HOME_SEQ = 0
NAV_TAKEOFF = C.NAV_TAKEOFF
NAV_LAND = C.NAV_LAND
DO_LAND_START = 189
FRAMES_NAV = {0, 3, 5, 6, 10, 11}
FRAMES_DO = {0, 2, 3, 5, 6}
COMMANDS = {C.NAV_WAYPOINT, C.NAV_LOITER_UNLIM, C.NAV_LOITER_TURNS, C.NAV_LOITER_TIME, C.NAV_TAKEOFF,
            C.NAV_LOITER_TO_ALT, C.DO_CHANGE_SPEED, 20, C.NAV_LAND, 177, 183, DO_LAND_START}
command_name = C.command_name


def has_position(command: int) -> bool:
    return command in C.POSITIONAL


def commanded_radius_m(radius_m: float) -> float:
    """NAV_LOITER_UNLIM radius as ArduPlane stores it (whole metres), never below the plan's."""
    return float(math.ceil(radius_m - 1e-6))


def loiter_turns_radius_ok(radius_m: float) -> bool:
    r = abs(radius_m)
    return (r <= 255 and r == int(r)) or (255 < r <= 2550 and r % 10 == 0)


def check_item(it: MissionItem, where: str) -> None:
    """MissionError for what ArduPlane would refuse or silently fly differently."""
    if it.command == C.NAV_DELAY:
        raise MissionError(f"{where}: NAV_DELAY is skipped by ArduPlane while armed; expected a "
                           "staging loiter")
    if it.command not in COMMANDS:
        raise MissionError(f"{where}: command {it.command} is not flown by ArduPlane here; expected one of "
                           f"{sorted(COMMANDS)}")
    frames = FRAMES_NAV if has_position(it.command) else FRAMES_DO
    if it.frame not in frames:
        raise MissionError(f"{where}: frame {it.frame} not accepted by ArduPilot; expected one of {sorted(frames)}")
    if it.command == C.NAV_LOITER_TURNS:
        if not (0 <= it.param1 <= 255 and it.param1 == int(it.param1)):
            raise MissionError(f"{where}: turns {it.param1:g}; ArduPlane stores whole turns 0..255")
        if not loiter_turns_radius_ok(it.param3):
            raise MissionError(f"{where}: radius {it.param3:g} m is not stored exactly by ArduPlane "
                               "(whole metres to 255, tens of metres to 2550)")
    if it.command == C.NAV_LOITER_UNLIM and abs(it.param3) <= 1:
        raise MissionError(f"{where}: radius {it.param3:g} m would fall back to WP_LOITER_RAD; "
                           "expected the planned radius")
    if it.command == C.DO_CHANGE_SPEED and it.param1 != 0:
        raise MissionError(f"{where}: speed type {it.param1:g}; ArduPlane type 1 sets MIN_GROUNDSPEED, "
                           "expected 0 (airspeed)")


def build(plan, ap, f, opts, *, timing: str = "mission") -> tuple[list[MissionItem], dict]:
    """Items for one aircraft and the seq of each timeline event ({"join": seq, ...})."""
    sign = 1.0 if ap.direction == "cw" else -1.0           # p3: + clockwise (XML, AP)
    rel = FRAME_GLOBAL_RELATIVE_ALT_INT
    items: list[MissionItem] = []
    where: dict[str, int] = {}

    def add(**kw):
        items.append(MissionItem(seq=len(items), **kw))
        return len(items) - 1

    where["home"] = add(command=C.NAV_WAYPOINT, frame=FRAME_GLOBAL, current=1,
                        x=deg_to_e7(plan.launch_lat_deg), y=deg_to_e7(plan.launch_lon_deg),
                        z=C.q(plan.launch_alt_amsl_m))
    if opts.takeoff:
        x, y = C.enu_to_e7(plan, *f.takeoff_point)
        where["takeoff"] = add(command=C.NAV_TAKEOFF, frame=rel, param1=C.q(opts.takeoff_pitch_deg),
                               x=x, y=y, z=C.q(opts.takeoff_alt_m))
    where["speed"] = add(command=C.DO_CHANGE_SPEED, frame=FRAME_MISSION, param1=0.0,
                         param2=C.q(ap.airspeed_mps), param3=-1.0)
    if f.departure is not None:
        # the turn toward the staging circle, made at W for every aircraft alike: p2 is
        # ArduPlane's acceptance radius (AP_Mission: LOWBYTE(p1), whole metres); a small one makes
        # it switch legs at W's finish line instead of WP_RADIUS-scaled-by-turn-angle before it
        x, y = C.enu_to_e7(plan, *f.departure)
        where["departure"] = add(command=C.NAV_WAYPOINT, frame=rel, param2=float(round(opts.departure_accept_m)),
                                 x=x, y=y, z=C.q(f.transit_alt_m))
    # A and J too: with WP_RADIUS ArduPlane would hand over to the loiter ~50 m early and capture
    # the circle from inside that corner, differently for each course in wind; from the tangent
    # point itself L1 is already where its circle law settles. (The release form keeps the
    # autopilot's acceptance: the ground station sends it on from wherever it is on its circle.)
    accept = float(round(opts.departure_accept_m)) if f.departure is not None and timing == "mission" else 0.0
    x, y = C.enu_to_e7(plan, *f.arrive)
    where["staging_arrive"] = add(command=C.NAV_WAYPOINT, frame=rel, param2=accept, x=x, y=y,
                                  z=C.q(f.transit_alt_m))
    x, y = C.enu_to_e7(plan, *f.staging_command_center)
    if timing == "mission":
        where["staging"] = add(command=C.NAV_LOITER_TURNS, frame=rel, param1=float(f.hold_turns),
                               param2=1.0, param3=sign * f.staging_cmd_radius_m, param4=1.0,
                               x=x, y=y, z=C.q(f.transit_alt_m))
    else:
        where["staging"] = add(command=C.NAV_LOITER_UNLIM, frame=rel, param3=sign * f.staging_cmd_radius_m,
                               x=x, y=y, z=C.q(f.transit_alt_m))
    x, y = C.enu_to_e7(plan, *f.join)
    where["join"] = add(command=C.NAV_WAYPOINT, frame=rel, param2=accept, x=x, y=y, z=C.q(f.circle_alt_m))
    x, y = C.enu_to_e7(plan, *f.circle_command_center)
    where["circle"] = add(command=C.NAV_LOITER_UNLIM, frame=rel, param3=sign * f.circle_cmd_radius_m,
                          x=x, y=y, z=C.q(f.circle_alt_m))
    # the way home, never reached by itself: `convoy-mav land` jumps here (MAV_CMD_DO_LAND_START)
    route = landing_route(plan, f)
    x, y = C.enu_to_e7(plan, *route.leave)
    add(command=DO_LAND_START, frame=rel, x=x, y=y, z=C.q(f.circle_alt_m))
    add(command=C.NAV_WAYPOINT, frame=rel, param2=LEAVE_ACCEPT_M, x=x, y=y, z=C.q(f.circle_alt_m))
    x, y = C.enu_to_e7(plan, *route.transit)
    add(command=C.NAV_WAYPOINT, frame=rel, x=x, y=y, z=C.q(route.layer_m))
    x, y = C.enu_to_e7(plan, *route.entry)
    add(command=C.NAV_WAYPOINT, frame=rel, x=x, y=y, z=C.q(route.layer_m))
    x, y = C.enu_to_e7(plan, *route.approach)
    where["land_approach"] = add(command=C.NAV_WAYPOINT, frame=rel, x=x, y=y, z=C.q(LAND_APPROACH_ALT_M))
    x, y = C.enu_to_e7(plan, *route.touchdown)
    where["land"] = add(command=C.NAV_LAND, frame=rel, x=x, y=y, z=0.0)
    return items, where
