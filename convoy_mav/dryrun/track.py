"""Measure the loiter circle an aircraft actually flew (pure; the track comes from formats.tlog).

``fit_circle`` (from control.circle, shared with the in-flight measurement) is a least-squares
circle fit (algebraic Kasa fit, refined by Gauss-Newton on the geometric distances). ``loiter_stats`` reports the flown radius as the distance of each sample
from the commanded centre (mean, min, max: in wind the path is not a circle, and its wobble about
the centre the autopilot aims at is what matters), the least-squares circle, the direction of
flight, and how far the fitted centre lies from the commanded one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from convoy_mav.control.circle import Circle, fit_circle  # noqa: F401  (re-exported)
from convoy_mav.formats.tlog import Track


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


def roll_start_s(time_s: np.ndarray, groundspeed_mps: np.ndarray, after_s: float,
                 speed_mps: float = 2.0, within_s: float = 30.0) -> float | None:
    """When the take-off roll began: the first crossing of `speed_mps` groundspeed after `after_s`
    (seconds, the track's clock), interpolated between samples; None when the aircraft was not
    standing still then (already airborne) or did not move within `within_s`."""
    t, gs = np.asarray(time_s, float), np.asarray(groundspeed_mps, float)
    k = np.nonzero(t >= after_s)[0]
    if len(k) < 2 or gs[k[0]] >= speed_mps:
        return None
    t, gs = t[k], gs[k]
    up = np.nonzero((gs >= speed_mps) & (t <= after_s + within_s))[0]
    if not len(up):
        return None
    i = up[0]
    return float(np.interp(speed_mps, gs[i - 1:i + 1], t[i - 1:i + 1]))
