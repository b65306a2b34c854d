"""Geodesy in one place: geodetic <-> local ENU (metres) and geodesic distances.

The local frame is the paper's: origin at a reference point, x east, y north, z up, metres.

Two earths:
- "wgs84" (the default, the real world): the WGS-84 ellipsoid, via pymap3d.
- "ardupilot": the flat sphere ArduPilot's own location maths uses (AP_Common/Location.cpp:
  LATLON_TO_M = 0.011131884502145034 m per 1e-7 degree, longitude scaled by cos(latitude),
  get_distance_NE / offset_latlng). ArduPilot's SITL moves its simulated aircraft with that maths
  (SIM_Aircraft::update_position: location.offset(position.x, position.y)), so the SITL's world
  is that sphere: at 35 deg S a north metre of WGS-84 is 1.0034 of the SITL's, an east metre
  0.9989. A real aircraft flies WGS-84 metres; planning a SITL flight in them leaves each straight
  leg up to 0.34 % long or short by its direction (measured on SITL:
  sitl_tests/data/arduplane/geodesy-field1000). A real ArduPlane's legs take their WGS-84 time;
  its loiters, held in the sphere's metres, are ellipses 0.33 % narrow north-south and 0.11 %
  wide east-west (a lap 0.11 % short), which the plan does not model.
"""

from __future__ import annotations

import math

import pymap3d
from pymap3d import vincenty

EARTHS = ("wgs84", "ardupilot")
ARDUPILOT_M_PER_DEG = 0.011131884502145034 * 1e7      # LATLON_TO_M, metres per degree


def _check(earth: str) -> None:
    if earth not in EARTHS:
        raise ValueError(f"earth: {earth!r}; expected one of {', '.join(EARTHS)}")


def geodetic2enu(lat_deg: float, lon_deg: float, alt_m: float,
                 lat0_deg: float, lon0_deg: float, alt0_m: float, *, earth: str = "wgs84") -> tuple[float, float, float]:
    """Point -> (east_m, north_m, up_m) relative to the reference point, on `earth`."""
    if earth == "wgs84":
        e, n, u = pymap3d.geodetic2enu(lat_deg, lon_deg, alt_m, lat0_deg, lon0_deg, alt0_m)
        return float(e), float(n), float(u)
    _check(earth)
    dlon = (lon_deg - lon0_deg + 180.0) % 360.0 - 180.0
    n = (lat_deg - lat0_deg) * ARDUPILOT_M_PER_DEG
    e = dlon * ARDUPILOT_M_PER_DEG * math.cos(math.radians(0.5 * (lat_deg + lat0_deg)))
    return float(e), float(n), float(alt_m - alt0_m)


def enu2geodetic(east_m: float, north_m: float, up_m: float,
                 lat0_deg: float, lon0_deg: float, alt0_m: float, *, earth: str = "wgs84") -> tuple[float, float, float]:
    """(east_m, north_m, up_m) relative to the reference point -> (lat_deg, lon_deg, alt_m), on `earth`."""
    if earth == "wgs84":
        lat, lon, alt = pymap3d.enu2geodetic(east_m, north_m, up_m, lat0_deg, lon0_deg, alt0_m)
        return float(lat), float(lon), float(alt)
    _check(earth)
    lat = lat0_deg + north_m / ARDUPILOT_M_PER_DEG
    lon = lon0_deg + east_m / (ARDUPILOT_M_PER_DEG * math.cos(math.radians(0.5 * (lat + lat0_deg))))
    return float(lat), float((lon + 180.0) % 360.0 - 180.0), float(alt0_m + up_m)


def earth_of(plan) -> str:
    """The earth a plan (Plan, its scenario's AutopilotSpec, or plan.json as a dict) is laid out
    on: "ardupilot" when it is for ArduPilot SITL vehicles (sitl_earth), else "wgs84"."""
    v = plan.get("sitl_earth", False) if isinstance(plan, dict) else getattr(plan, "sitl_earth", False)
    return "ardupilot" if v else "wgs84"


def distance_m(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """Geodesic distance on the WGS-84 ellipsoid, metres (Vincenty)."""
    dist, _az = vincenty.vdist(lat1_deg, lon1_deg, lat2_deg, lon2_deg)
    return float(dist)
