"""Fleet size and coverage timing (paper section IV, Corollary 4.1).

Every aircraft flies an optimal convoy protection path: a circle of radius R whose chord inside
the convoy circle is a diameter, so each lap of 2*pi*R spends 2R*asin(r/R) inside (Theorem 3.4).
N aircraft spaced a lap/N apart in time cover continuously when N*dwell >= lap (eq. 24).
Times are seconds; in still air lap = 2*pi*R/V and dwell = 2R*asin(r/R)/V.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# Relative tolerance for deciding that lap/dwell is an exact integer (r/R = sin(pi/4) -> 4).
INTEGER_TOL = 1e-9


@dataclass(frozen=True)
class FleetSizing:
    """N for given lap and dwell times, and the timing slack each handoff then has.

    `slack_s` = dwell_s - lap_s/n: how far (s) consecutive aircraft may drift apart in timing
    before a gap opens (0 at an exact integer, infinite when one aircraft covers forever).
    `n_geometric` is N before any handoff margin was applied.
    """

    n: int
    n_geometric: int
    ratio: float          # lap_s / dwell_s (pi/asin(r/R) in still air)
    lap_s: float
    dwell_s: float
    slack_s: float
    handoff_margin_s: float


def _ceil_tol(q: float) -> int:
    """ceil(q), but a q within INTEGER_TOL (relative) of an integer counts as that integer."""
    k = round(q)
    if abs(q - k) <= INTEGER_TOL * max(1.0, abs(q)):
        return int(k)
    return int(math.ceil(q))


def fleet_sizing_times(lap_s: float, dwell_s: float, handoff_margin_s: float = 0.0) -> FleetSizing:
    """N = ceil(lap/dwell) with an integer tolerance, raised until the slack >= handoff_margin_s."""
    if not (lap_s > 0 and dwell_s > 0 and math.isfinite(lap_s)):
        raise ValueError(f"lap_s and dwell_s must be positive, got lap_s={lap_s!r}, dwell_s={dwell_s!r}")
    if handoff_margin_s < 0 or not math.isfinite(handoff_margin_s):
        raise ValueError(f"handoff_margin_s must be >= 0, got {handoff_margin_s!r}")
    if math.isinf(dwell_s):  # one aircraft never leaves the convoy circle
        return FleetSizing(1, 1, 0.0, lap_s, dwell_s, math.inf, handoff_margin_s)
    q = lap_s / dwell_s
    n0 = max(1, _ceil_tol(q))
    n = n0
    tol = INTEGER_TOL * lap_s
    # A margin larger than the dwell can never be met by adding aircraft.
    if handoff_margin_s >= dwell_s:
        raise ValueError(f"handoff_margin_s={handoff_margin_s!r} s must be shorter than the dwell "
                         f"{dwell_s:.3f} s")
    if handoff_margin_s > 0:
        # dwell - lap/n >= margin  <=>  n >= lap / (dwell - margin)
        n = max(n0, _ceil_tol(lap_s / (dwell_s - handoff_margin_s)))
    while dwell_s - lap_s / n < handoff_margin_s - tol:   # guard against rounding
        n += 1
    slack = dwell_s - lap_s / n
    if abs(slack) <= tol:
        slack = 0.0
    return FleetSizing(n, n0, q, lap_s, dwell_s, slack, handoff_margin_s)


def fleet_sizing(r: float, R: float, *, speed_mps: float = 1.0, handoff_margin_s: float = 0.0) -> FleetSizing:
    """Still-air fleet sizing from the geometry (eq. 24), times at `speed_mps`."""
    _check_radii(r, R)
    if not speed_mps > 0:
        raise ValueError(f"speed_mps must be positive, got {speed_mps!r}")
    lap_s = 2.0 * math.pi * R / speed_mps
    if r >= R:
        return fleet_sizing_times(lap_s, math.inf, handoff_margin_s)
    dwell_s = 2.0 * R * math.asin(r / R) / speed_mps      # Theorem 3.4
    return fleet_sizing_times(lap_s, dwell_s, handoff_margin_s)


def fleet_size(r: float, R: float, *, speed_mps: float = 1.0, handoff_margin_s: float = 0.0) -> int:
    """Minimum number of UAVs for continuous coverage, N = ceil(pi / asin(r/R)) (eq. 24).

    1 when r >= R. Exact integers are decided with a tolerance (r/R = sin(pi/4) gives 4).
    With handoff_margin_s > 0, N grows until each handoff has that much timing slack at
    `speed_mps`. See fleet_sizing() for the slack itself.
    """
    return fleet_sizing(r, R, speed_mps=speed_mps, handoff_margin_s=handoff_margin_s).n


def _check_radii(r: float, R: float) -> None:
    for name, v in (("r", r), ("R", R)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive finite length, got {v!r}")


@dataclass(frozen=True)
class Coverage:
    """What k aircraft, spaced lap/k apart in time, give.

    `covered_fraction` = min(1, k*dwell/lap) (k*asin(r/R)/pi in still air); `gap_s` is the length
    of each gap per lap (0 when covering); `slack_s` = dwell - lap/k (negative = gap);
    `slots` are the entry offsets (s) of the k aircraft within one lap.
    """

    k: int
    covered_fraction: float
    gap_s: float
    gaps_per_lap: int
    slack_s: float
    slots: tuple[float, ...]


def coverage(k: int, lap_s: float, dwell_s: float) -> Coverage:
    """Coverage given by k aircraft on the same lap, evenly spaced in time (equal, minimal gaps)."""
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k!r}")
    spacing = lap_s / k
    slots = tuple(i * spacing for i in range(k))
    if math.isinf(dwell_s):
        return Coverage(k, 1.0, 0.0, 0, math.inf, slots)
    slack = dwell_s - spacing
    if abs(slack) <= INTEGER_TOL * lap_s:
        slack = 0.0
    gap = max(0.0, -slack)
    frac = min(1.0, k * dwell_s / lap_s)
    return Coverage(k, frac, gap, k if gap > 0 else 0, slack, slots)
