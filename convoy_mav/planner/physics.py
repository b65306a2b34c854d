"""From what operators know to the paper's R and r."""

from __future__ import annotations

import math

G_MPS2 = 9.80665  # standard gravity


def turn_radius_m(airspeed_mps: float, bank_deg: float) -> float:
    """Coordinated-turn radius R = V^2 / (g tan(bank)) for speed V (m/s) and bank (deg)."""
    if not (math.isfinite(airspeed_mps) and airspeed_mps > 0):
        raise ValueError(f"airspeed_mps must be positive, got {airspeed_mps!r}")
    if not (0 < bank_deg < 90):
        raise ValueError(f"bank_deg must be in (0, 90), got {bank_deg!r}")
    return airspeed_mps ** 2 / (G_MPS2 * math.tan(math.radians(bank_deg)))


def footprint_radius_m(altitude_agl_m: float, fov_deg: float) -> float:
    """Ground radius seen by a nadir camera with full cone angle fov_deg at height altitude_agl_m."""
    if not (math.isfinite(altitude_agl_m) and altitude_agl_m > 0):
        raise ValueError(f"altitude_agl_m must be positive, got {altitude_agl_m!r}")
    if not (0 < fov_deg < 180):
        raise ValueError(f"fov_deg must be in (0, 180), got {fov_deg!r}")
    return altitude_agl_m * math.tan(math.radians(fov_deg) / 2.0)


def compass_deg_from_theta(theta_rad: float) -> float:
    """ENU heading (rad, CCW from east) -> compass heading (deg, clockwise from north) in [0, 360)."""
    return (90.0 - math.degrees(theta_rad)) % 360.0


def theta_from_compass_deg(compass_deg: float) -> float:
    """Compass heading (deg, clockwise from north) -> ENU heading (rad, CCW from east) in [0, 2pi)."""
    return math.radians(90.0 - compass_deg) % (2.0 * math.pi)
