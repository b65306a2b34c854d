"""Time along a loiter circle flown over the ground in a steady wind.

The autopilot holds a ground circle of radius R at constant airspeed V. With wind W (the air's
velocity over the ground) the groundspeed along the circle's tangent t is
    vg = W.t + sqrt(V^2 - (W x t)^2)
(from |vg*t - W| = V), so time per metre varies round the circle and the time spent on the arc
inside the convoy disk depends on where that arc lies. Times are integrated numerically
(composite Gauss-Legendre); no closed form is assumed.

Frame: ENU metres, angles CCW from east in radians; `direction` +1 = CCW, -1 = CW.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

TWO_PI = 2.0 * math.pi
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


def wind_vector_mps(speed_mps: float, from_deg: float) -> tuple[float, float]:
    """(east, north) velocity of the air for wind of speed_mps blowing FROM compass from_deg."""
    to = math.radians(from_deg + 180.0)
    return speed_mps * math.sin(to), speed_mps * math.cos(to)


def groundspeed_mps(track_theta: np.ndarray | float, airspeed_mps: float,
                    wind_e_mps: float, wind_n_mps: float) -> np.ndarray | float:
    """Groundspeed along ground track direction(s) track_theta (rad, CCW from east)."""
    if wind_e_mps == 0.0 and wind_n_mps == 0.0 and airspeed_mps > 0:
        # still air: the formula below gives (+-0) + sqrt(V*V) = V exactly (a correctly rounded
        # sqrt of a rounded square returns the number), so skip the trigonometry
        if np.ndim(track_theta) == 0:
            return float(airspeed_mps) if isinstance(track_theta, float) else np.float64(airspeed_mps)
        return np.full(np.shape(track_theta), float(airspeed_mps))
    te, tn = np.cos(track_theta), np.sin(track_theta)
    along = wind_e_mps * te + wind_n_mps * tn
    cross = wind_e_mps * tn - wind_n_mps * te
    disc = airspeed_mps ** 2 - cross ** 2
    return along + np.sqrt(np.maximum(disc, 0.0))


@dataclass(frozen=True)
class CircleTrack:
    """A ground circle flown at constant airspeed in a steady wind.

    center_e_m/center_n_m: circle centre (ENU m); radius_m; direction +1 CCW / -1 CW;
    airspeed_mps; wind_e_mps/wind_n_mps: air velocity over the ground.
    """

    center_e_m: float
    center_n_m: float
    radius_m: float
    direction: int
    airspeed_mps: float
    wind_e_mps: float = 0.0
    wind_n_mps: float = 0.0

    def __post_init__(self):
        if self.direction not in (1, -1):
            raise ValueError(f"direction must be +1 (CCW) or -1 (CW), got {self.direction!r}")
        if not self.radius_m > 0:
            raise ValueError(f"radius_m must be positive, got {self.radius_m!r}")
        w = math.hypot(self.wind_e_mps, self.wind_n_mps)
        if not w < self.airspeed_mps:
            raise ValueError(f"wind {w:.2f} m/s must be slower than the airspeed "
                             f"{self.airspeed_mps:.2f} m/s to hold a circle")

    # --- geometry -------------------------------------------------------------------------
    def track_theta(self, phi):
        """Ground track heading (rad, CCW from east) at angle phi about the centre."""
        return np.asarray(phi) + self.direction * math.pi / 2

    def point(self, phi: float) -> tuple[float, float]:
        return (self.center_e_m + self.radius_m * math.cos(phi),
                self.center_n_m + self.radius_m * math.sin(phi))

    def groundspeed(self, phi):
        return groundspeed_mps(self.track_theta(phi), self.airspeed_mps, self.wind_e_mps, self.wind_n_mps)

    # --- time -----------------------------------------------------------------------------
    def time_s(self, phi_start: float, sweep_rad: float, panels: int | None = None) -> float:
        """Seconds to fly `sweep_rad` (>= 0) of the circle from angle phi_start, in the direction."""
        if sweep_rad <= 0:
            return 0.0
        if panels is None:
            panels = max(8, int(math.ceil(256 * sweep_rad / TWO_PI)))
        s, w = _gl_nodes(float(sweep_rad), int(panels))
        if phi_start == 0.0:
            # a lap, or a sweep from angle 0 (angle_after): the nodes do not depend on the
            # circle's radius or centre, so their groundspeeds are computed once per wind,
            # airspeed and direction (make_plan times hundreds of radii in its searches)
            vg = _groundspeed_at(float(sweep_rad), int(panels), self.direction, self.airspeed_mps,
                                 self.wind_e_mps, self.wind_n_mps)
        else:
            vg = self.groundspeed(phi_start + self.direction * s)
        return float(np.sum(w * self.radius_m / vg))

    @cached_property
    def lap_s(self) -> float:
        """Seconds for one full lap (independent of where the circle is)."""
        return self.time_s(0.0, TWO_PI, panels=512)

    @cached_property
    def _table(self):
        """Cumulative time from angle 0 along the direction of flight, on a fine grid."""
        sweep, hw, vg = _table_nodes(self.direction, self.airspeed_mps, self.wind_e_mps, self.wind_n_mps)
        dt = np.sum(hw * self.radius_m / vg, axis=1)
        return sweep, np.concatenate([[0.0], np.cumsum(dt)])

    def angle_after(self, phi_start: float, t_s: float) -> float:
        """Angle about the centre reached t_s seconds after passing phi_start (t_s may be negative)."""
        lap = self.lap_s
        sweep_tab, time_tab = self._table
        # Work in sweep measured from angle 0 along the direction: s0 = sweep at phi_start.
        s0 = (self.direction * phi_start) % TWO_PI
        # exact time to s0 (the table is only a starting point for the inversion)
        t0 = self.time_s(0.0, s0, panels=max(8, int(256 * s0 / TWO_PI) + 1)) if s0 > 0 else 0.0
        target = (t0 + t_s) % lap
        s = float(np.interp(target, time_tab, sweep_tab))
        # Newton on T(s) = target with dT/ds = R / vg.
        for _ in range(4):
            ts = self.time_s(0.0, s, panels=max(8, int(256 * s / TWO_PI) + 1)) if s > 0 else 0.0
            vg = float(self.groundspeed(self.direction * s))
            s -= (ts - target) * vg / self.radius_m
        return (self.direction * s) % TWO_PI

    def position_after(self, phi_start: float, t_s: float) -> tuple[float, float]:
        return self.point(self.angle_after(phi_start, t_s))

    def angles_at(self, phi_start: float, times_s: np.ndarray) -> np.ndarray:
        """Angles at many times after phi_start, interpolated in the time table (for sampling)."""
        sweep_tab, time_tab = self._table
        s0 = (self.direction * phi_start) % TWO_PI
        t0 = float(np.interp(s0, sweep_tab, time_tab))
        s = np.interp((t0 + np.asarray(times_s)) % self.lap_s, time_tab, sweep_tab)
        return (self.direction * s) % TWO_PI


# -- node grids and their groundspeeds, shared by every circle of the same wind and airspeed ------
# (the same floating-point operations as computing them per circle, so the same results, bit for bit)
@lru_cache(maxsize=512)
def _gl_nodes(sweep_rad: float, panels: int) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre nodes (sweep from 0, rad) and weights over [0, sweep_rad]."""
    edges = np.linspace(0.0, sweep_rad, panels + 1)
    half = 0.5 * (edges[1:] - edges[:-1])
    mid = 0.5 * (edges[1:] + edges[:-1])
    s = (mid[:, None] + half[:, None] * _GL_X[None, :]).ravel()
    w = (half[:, None] * _GL_W[None, :]).ravel()
    s.flags.writeable = w.flags.writeable = False
    return s, w


@lru_cache(maxsize=512)
def _groundspeed_at(sweep_rad: float, panels: int, direction: int, airspeed_mps: float,
                    wind_e_mps: float, wind_n_mps: float) -> np.ndarray:
    """Groundspeeds at the nodes of _gl_nodes(sweep_rad, panels), swept from angle 0."""
    s, _ = _gl_nodes(sweep_rad, panels)
    phi = 0.0 + direction * s
    vg = np.asarray(groundspeed_mps(np.asarray(phi) + direction * math.pi / 2, airspeed_mps,
                                    wind_e_mps, wind_n_mps))
    vg.flags.writeable = False
    return vg


@lru_cache(maxsize=64)
def _table_nodes(direction: int, airspeed_mps: float, wind_e_mps: float, wind_n_mps: float):
    """CircleTrack._table's grid: sweep edges, half-width x weight, and groundspeed per node."""
    n = 2048
    sweep = np.linspace(0.0, TWO_PI, n + 1)
    half = 0.5 * (sweep[1:] - sweep[:-1])
    mid = 0.5 * (sweep[1:] + sweep[:-1])
    s = mid[:, None] + half[:, None] * _GL_X[None, :]
    hw = half[:, None] * _GL_W[None, :]
    vg = groundspeed_mps(np.asarray(direction * s) + direction * math.pi / 2, airspeed_mps,
                         wind_e_mps, wind_n_mps)
    for a in (sweep, hw, vg):
        a.flags.writeable = False
    return sweep, hw, vg


def clear_caches() -> None:
    """Forget the shared node grids (benchmarks time a cold `make_plan`, as one `convoy-mav plan` runs)."""
    for fn in (_gl_nodes, _groundspeed_at, _table_nodes):
        fn.cache_clear()


def chord_half_angle(radius_m: float, center_dist_m: float, r_m: float) -> float:
    """Half the angle (about the circle centre) of the circle's arc inside the convoy disk.

    0 when the circle misses the disk, pi when the circle lies wholly inside it. With
    center_dist_m = sqrt(R^2 - r^2) this is asin(r/R): the circle then crosses the convoy circle
    at both ends of the convoy diameter perpendicular to the centre direction.
    """
    R, d, r = radius_m, center_dist_m, r_m
    if R + d <= r:
        return math.pi          # the whole circle is inside the disk
    if d >= R + r or d <= R - r:
        return 0.0              # the circle misses the disk or encloses it
    c = (R * R + d * d - r * r) / (2.0 * R * d)
    return math.acos(max(-1.0, min(1.0, c)))


@dataclass(frozen=True)
class ChordTiming:
    """The inside arc of a circle centred center_dist_m from the convoy at ENU bearing gamma_rad."""

    gamma_rad: float          # ENU angle of the circle centre seen from the convoy
    entry_phi_rad: float      # angle about the circle centre where the aircraft enters the disk
    half_angle_rad: float
    dwell_s: float
    lap_s: float


def chord_timing(radius_m: float, center_dist_m: float, r_m: float, gamma_rad: float,
                 direction: int, airspeed_mps: float, wind_e_mps: float = 0.0,
                 wind_n_mps: float = 0.0) -> ChordTiming:
    """Dwell and lap time for a circle whose centre sits center_dist_m from the convoy at gamma."""
    cx, cy = center_dist_m * math.cos(gamma_rad), center_dist_m * math.sin(gamma_rad)
    trk = CircleTrack(cx, cy, radius_m, direction, airspeed_mps, wind_e_mps, wind_n_mps)
    beta = chord_half_angle(radius_m, center_dist_m, r_m)
    mid = gamma_rad + math.pi                 # the circle's point nearest the convoy
    entry = (mid - direction * beta) % TWO_PI
    if beta >= math.pi:
        dwell = math.inf
    else:
        dwell = trk.time_s(entry, 2.0 * beta)
    return ChordTiming(gamma_rad % TWO_PI, entry, beta, dwell, trk.lap_s)


def upwind_gamma(direction: int, wind_from_deg: float) -> float:
    """Centre bearing (ENU rad) that puts the middle of the inside arc heading straight into wind.

    Groundspeed depends only on the angle between track and wind, is lowest flying into wind and
    symmetric about it, so the inside arc collects the most time when centred there.
    """
    into = math.radians(90.0 - wind_from_deg)   # ENU heading pointing where the wind comes from
    # mid-arc point is at gamma+pi about the centre, where the track is gamma+pi+direction*pi/2
    return (into - math.pi - direction * math.pi / 2) % TWO_PI
