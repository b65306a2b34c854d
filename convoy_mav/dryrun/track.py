"""Measure the loiter circle an aircraft actually flew (pure; the track comes from formats.tlog).

``fit_circle`` is a least-squares circle fit (algebraic Kasa fit, refined by Gauss-Newton on the
geometric distances). ``loiter_stats`` reports the flown radius as the distance of each sample
from the commanded centre (mean, min, max: in wind the path is not a circle, and its wobble about
the centre the autopilot aims at is what matters), the least-squares circle, the direction of
flight, and how far the fitted centre lies from the commanded one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from convoy_mav.formats.tlog import Track


@dataclass(frozen=True)
class Circle:
    center_east_m: float
    center_north_m: float
    radius_m: float
    rms_residual_m: float


@dataclass(frozen=True)
class LoiterStats:
    """The flown circle over a time window, in metres from the commanded centre's frame."""

    mean_radius_m: float           # mean distance of the samples from the commanded centre
    min_radius_m: float
    max_radius_m: float
    fit_radius_m: float            # least-squares radius
    direction: str                 # "cw" or "ccw" (seen from above)
    center_east_m: float           # fitted centre relative to the commanded centre
    center_north_m: float
    samples: int
    laps: float                    # turns flown in the window

    @property
    def center_offset_m(self) -> float:
        return math.hypot(self.center_east_m, self.center_north_m)


def fit_circle(east_m: np.ndarray, north_m: np.ndarray) -> Circle:
    """Least-squares circle through points (metres). Needs 3 or more non-collinear points."""
    x = np.asarray(east_m, dtype=float)
    y = np.asarray(north_m, dtype=float)
    if x.shape != y.shape or x.size < 3:
        raise ValueError(f"fit_circle: need >= 3 points of equal count, got {x.size} and {y.size}")
    mx, my = x.mean(), y.mean()
    u, v = x - mx, y - my                     # centred for conditioning
    sv = np.linalg.svd(np.column_stack((u, v)), compute_uv=False)
    if sv[0] == 0.0 or sv[1] < 1e-9 * sv[0]:
        raise ValueError("fit_circle: points are collinear or coincident")
    # Kasa: u^2 + v^2 = 2 a u + 2 b v + c
    a_mat = np.column_stack((2.0 * u, 2.0 * v, np.ones_like(u)))
    sol, *_ = np.linalg.lstsq(a_mat, u * u + v * v, rcond=None)
    a, b, c = sol
    r = math.sqrt(max(c + a * a + b * b, 0.0))
    if not np.isfinite(r) or r == 0.0:
        raise ValueError("fit_circle: points are collinear or coincident")
    for _ in range(20):                       # Gauss-Newton on d_i = |p_i - centre| - r
        dx, dy = u - a, v - b
        d = np.hypot(dx, dy)
        d[d == 0.0] = 1e-12
        res = d - r
        jac = np.column_stack((-dx / d, -dy / d, -np.ones_like(d)))
        step, *_ = np.linalg.lstsq(jac, -res, rcond=None)
        a, b, r = a + step[0], b + step[1], r + step[2]
        if abs(step).max() < 1e-9:
            break
    d = np.hypot(u - a, v - b)
    return Circle(float(a + mx), float(b + my), float(r), float(np.sqrt(np.mean((d - r) ** 2))))


def loiter_stats(track: Track, center_lat_deg: float, center_lon_deg: float,
                 t_from_s: float, t_to_s: float | None = None) -> LoiterStats:
    """The circle flown from t_from_s (to t_to_s) around a commanded centre."""
    part = track.since(t_from_s, t_to_s)
    if len(part) < 3:
        raise ValueError(f"loiter_stats: {len(part)} samples after t={t_from_s}, need >= 3")
    east, north = part.enu_m(center_lat_deg, center_lon_deg)
    return circle_stats(east, north)


def circle_stats(east_m: np.ndarray, north_m: np.ndarray) -> LoiterStats:
    """LoiterStats of points given in metres relative to the commanded centre."""
    east = np.asarray(east_m, dtype=float)
    north = np.asarray(north_m, dtype=float)
    c = fit_circle(east, north)
    d = np.hypot(east, north)
    ang = np.unwrap(np.arctan2(north, east))
    swept = float(ang[-1] - ang[0])             # + counter-clockwise
    return LoiterStats(mean_radius_m=float(d.mean()), min_radius_m=float(d.min()),
                       max_radius_m=float(d.max()), fit_radius_m=c.radius_m,
                       direction="ccw" if swept > 0.0 else "cw",
                       center_east_m=c.center_east_m, center_north_m=c.center_north_m,
                       samples=int(east.size), laps=abs(swept) / (2.0 * math.pi))
