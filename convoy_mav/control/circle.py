"""The circle an aircraft really flies, measured from its telemetry (pure, no sockets).

`fit_circle` is a least-squares circle fit (algebraic Kasa fit, refined by Gauss-Newton on the
geometric distances). `CircleWindow` keeps the positions (GLOBAL_POSITION_INT lat/lon, turned
into ENU metres about the PLANNED centre) of one aircraft while it flies its circle's loiter
item, over a sliding window of about one lap after joining, and fits them: centre offset from
the plan, radius, rms residual, arc covered and the lap it takes. "On its circle" is decided from
that geometry (`FlownCircle.steady`, `CircleWindow.on_circle`), never from the planned radius:
an aircraft flying a circle 30 % wide is still on its circle.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from convoy_mav.geo import geodetic2enu

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Circle:
    center_east_m: float
    center_north_m: float
    radius_m: float
    rms_residual_m: float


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


@dataclass(frozen=True)
class FlownCircle:
    """One measurement of the flown circle. Centre in metres east/north of the PLANNED centre."""

    center_east_m: float
    center_north_m: float
    radius_m: float
    rms_residual_m: float
    arc_rad: float              # angle swept about the fitted centre over the window (>= 0)
    lap_s: float                # time one lap takes at the window's mean angular rate
    direction: int              # +1 CCW, -1 CW
    t_from_s: float             # window, s after T0
    t_to_s: float
    samples: int
    drift_m: float = 0.0        # radius fitted to the newer half of the window - the older half

    @property
    def center_offset_m(self) -> float:
        return math.hypot(self.center_east_m, self.center_north_m)

    def steady(self, max_rms_m: float, min_arc_rad: float, max_drift_m: float = math.inf) -> bool:
        """A steady circle: the track fits it within max_rms_m over at least min_arc_rad, and
        its two halves agree on the radius within max_drift_m (a track still spiralling onto a
        new radius fits a circle loosely, but its halves disagree)."""
        return (self.rms_residual_m <= max_rms_m and self.arc_rad >= min_arc_rad
                and abs(self.drift_m) <= max_drift_m)

    def to_json(self) -> dict:
        return {"center_offset_m": round(self.center_offset_m, 2),
                "center_east_m": round(self.center_east_m, 2), "center_north_m": round(self.center_north_m, 2),
                "radius_m": round(self.radius_m, 2), "rms_residual_m": round(self.rms_residual_m, 2),
                "arc_deg": round(math.degrees(self.arc_rad), 1), "lap_s": round(self.lap_s, 2),
                "drift_m": round(self.drift_m, 2),
                "t_s": [round(self.t_from_s, 2), round(self.t_to_s, 2)], "samples": self.samples}


def measure_circle(t_s, east_m, north_m, max_arc_rad: float = TWO_PI) -> FlownCircle:
    """Fit the samples (time s, ENU m about the planned centre); when they sweep more than
    max_arc_rad, only the newest max_arc_rad of them (so a window holds about one lap)."""
    t = np.asarray(t_s, dtype=float)
    e = np.asarray(east_m, dtype=float)
    n = np.asarray(north_m, dtype=float)
    c = fit_circle(e, n)
    ang = np.unwrap(np.arctan2(n - c.center_north_m, e - c.center_east_m))
    k = np.abs(ang - ang[-1]) <= max_arc_rad + 1e-9
    if not k.all() and k.sum() >= 3:
        t, e, n = t[k], e[k], n[k]
        c = fit_circle(e, n)
        ang = np.unwrap(np.arctan2(n - c.center_north_m, e - c.center_east_m))
    swept = float(ang[-1] - ang[0])
    dt = float(t[-1] - t[0])
    lap = TWO_PI * dt / abs(swept) if swept != 0.0 else math.inf
    drift = 0.0
    half = t.size // 2
    if half >= 4:
        try:
            drift = fit_circle(e[half:], n[half:]).radius_m - fit_circle(e[:half], n[:half]).radius_m
        except ValueError:
            drift = math.inf
    return FlownCircle(c.center_east_m, c.center_north_m, c.radius_m, c.rms_residual_m, abs(swept), lap,
                       1 if swept > 0 else -1, float(t[0]), float(t[-1]), int(t.size), drift)


class CircleWindow:
    """One aircraft's positions on its circle's loiter item, for `measure`.

    Samples within `settle_s` of joining the item (or of `restart`, after its loiter was
    rewritten) are left out: the aircraft is still turning onto the circle. The window keeps
    `keep_s` seconds (set it to more than a lap: `measure` trims to the newest lap of arc).
    Fitting costs a least-squares solve, so `measure` refits at most every `refit_s`."""

    def __init__(self, center_lat_deg: float, center_lon_deg: float, *, settle_s: float, keep_s: float,
                 refit_s: float, earth: str = "wgs84"):
        self.lat0, self.lon0, self.earth = center_lat_deg, center_lon_deg, earth
        self.settle_s, self.keep_s, self.refit_s = settle_s, keep_s, refit_s
        self._pts: deque[tuple[float, float, float]] = deque()
        self.joined_s: float | None = None
        self._fit: FlownCircle | None = None
        self._fit_t = -math.inf
        self.last_en: tuple[float, float] | None = None

    def add(self, t_s: float, lat_deg: float, lon_deg: float, on_item: bool) -> tuple[float, float]:
        """A position sample (s after T0). Returns it in ENU metres about the planned centre."""
        e, n, _ = geodetic2enu(lat_deg, lon_deg, 0.0, self.lat0, self.lon0, 0.0, earth=self.earth)
        self.last_en = (e, n)
        if not on_item:
            self.joined_s = None
            self._clear()
            return e, n
        if self.joined_s is None:
            self.joined_s = t_s
        if t_s - self.joined_s >= self.settle_s:
            self._pts.append((t_s, e, n))
            while self._pts and t_s - self._pts[0][0] > self.keep_s:
                self._pts.popleft()
        return e, n

    def restart(self, t_s: float) -> None:
        """The loiter was rewritten and restarted at t_s: measure afresh after settling."""
        self.joined_s = t_s
        self._clear()

    def _clear(self) -> None:
        self._pts.clear()
        self._fit, self._fit_t = None, -math.inf

    def measure(self, t_s: float, rms_limit_m=lambda radius_m: 3.0, recent_s: float | None = None,
                min_samples: int = 5) -> FlownCircle | None:
        """The newest fit (refitted when older than refit_s), or None without enough samples.

        When the whole window does not fit a circle within rms_limit_m(radius) but its newest
        `recent_s` seconds do, the older samples were not on this circle (the approach to it:
        an autopilot makes the loiter item current long before it reaches the circle) and are
        dropped."""
        if t_s - self._fit_t < self.refit_s:
            return self._fit
        if len(self._pts) < min_samples:
            return self._fit
        self._fit_t = t_s
        t, e, n = (np.array(c) for c in zip(*self._pts))
        try:
            fit = measure_circle(t, e, n)
        except ValueError:                # a straight stretch: no circle (yet)
            fit = None
        k = t >= t[-1] - recent_s if recent_s else np.ones(t.size, dtype=bool)
        if k.sum() >= min_samples and not k.all():
            try:
                rec = measure_circle(t[k], e[k], n[k])
            except ValueError:
                rec = None
            # the older samples fit worse than the recent ones alone: they are not on this
            # circle (a fit through the approach and the circle is a big loose circle whose own
            # radius would excuse its residual, so the residuals are compared, not limited)
            if rec is not None and rec.rms_residual_m <= rms_limit_m(rec.radius_m):
                if fit is None or fit.rms_residual_m > 2.0 * rec.rms_residual_m + 0.5:
                    while self._pts and self._pts[0][0] < rec.t_from_s:
                        self._pts.popleft()
                    fit = rec
        self._fit = fit
        return fit

    def on_circle(self, fit: FlownCircle | None, *, max_rms_m: float, min_arc_rad: float,
                  off_tol_m: float, on_tol_m: float | None = None) -> bool:
        """On its circle: its track fits a steady circle about the loiter's centre (within
        off_tol_m of it: the turn that joins the circle fits a circle too, about another centre),
        and the newest sample lies on it (within on_tol_m; default max_rms_m)."""
        if fit is None or self.last_en is None or self.joined_s is None:
            return False
        if not fit.steady(max_rms_m, min_arc_rad) or fit.center_offset_m > off_tol_m:
            return False
        e, n = self.last_en
        on_tol_m = max_rms_m if on_tol_m is None else on_tol_m
        return abs(math.hypot(e - fit.center_east_m, n - fit.center_north_m) - fit.radius_m) <= on_tol_m
