"""Geodesy in one place: geodetic <-> local ENU (metres) and geodesic distances, via pymap3d.

The local frame is the paper's: origin at a reference point, x east, y north, z up, metres.
"""

from __future__ import annotations

import pymap3d
from pymap3d import vincenty


def geodetic2enu(lat_deg: float, lon_deg: float, alt_m: float,
                 lat0_deg: float, lon0_deg: float, alt0_m: float) -> tuple[float, float, float]:
    """WGS-84 point -> (east_m, north_m, up_m) relative to the reference point."""
    e, n, u = pymap3d.geodetic2enu(lat_deg, lon_deg, alt_m, lat0_deg, lon0_deg, alt0_m)
    return float(e), float(n), float(u)


def enu2geodetic(east_m: float, north_m: float, up_m: float,
                 lat0_deg: float, lon0_deg: float, alt0_m: float) -> tuple[float, float, float]:
    """(east_m, north_m, up_m) relative to the reference point -> (lat_deg, lon_deg, alt_m)."""
    lat, lon, alt = pymap3d.enu2geodetic(east_m, north_m, up_m, lat0_deg, lon0_deg, alt0_m)
    return float(lat), float(lon), float(alt)


def distance_m(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """Geodesic distance on the WGS-84 ellipsoid, metres (Vincenty)."""
    dist, _az = vincenty.vdist(lat1_deg, lon1_deg, lat2_deg, lon2_deg)
    return float(dist)
