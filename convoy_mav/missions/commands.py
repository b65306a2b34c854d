"""MAV_CMD numbers used by convoy-mav (common.xml) and small helpers shared by both dialects."""

from __future__ import annotations

from convoy_mav.geo import earth_of, enu2geodetic
from convoy_mav.missions.items import deg_to_e7

NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_LOITER_TURNS = 18
NAV_LOITER_TIME = 19
NAV_LAND = 21
NAV_TAKEOFF = 22
NAV_LOITER_TO_ALT = 31
NAV_DELAY = 93
DO_CHANGE_SPEED = 178

NAMES = {16: "NAV_WAYPOINT", 17: "NAV_LOITER_UNLIM", 18: "NAV_LOITER_TURNS", 19: "NAV_LOITER_TIME",
         20: "NAV_RETURN_TO_LAUNCH", 21: "NAV_LAND", 22: "NAV_TAKEOFF", 31: "NAV_LOITER_TO_ALT",
         93: "NAV_DELAY", 177: "DO_JUMP", 178: "DO_CHANGE_SPEED", 183: "DO_SET_SERVO"}
# commands that carry a position (lat/lon/alt in x/y/z)
POSITIONAL = {16, 17, 18, 19, 21, 22, 31}


def command_name(command: int) -> str:
    return NAMES.get(command, f"MAV_CMD {command}")


def enu_to_e7(plan, e_m: float, n_m: float) -> tuple[int, int]:
    """Local ENU (about the convoy) -> (lat*1e7, lon*1e7) through convoy_mav.geo."""
    lat, lon, _ = enu2geodetic(e_m, n_m, 0.0, plan.convoy_lat_deg, plan.convoy_lon_deg, plan.convoy_alt_amsl_m,
                               earth=earth_of(plan))
    return deg_to_e7(lat), deg_to_e7(lon)


def q(value: float, step: float = 0.01) -> float:
    """Quantise a parameter so that files written with 8 (or 6) decimals give it back exactly."""
    return round(round(value / step) * step, 6)
