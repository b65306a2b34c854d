"""Coverage of the convoy measured from flown tracks (pure; no I/O).

The convoy is covered at time t when at least one aircraft is within the sensor radius r
(horizontal distance, metres) of the convoy centroid: the paper's convoy-circle criterion.
Tracks are resampled onto one time grid by linear interpolation; a track does not count
outside the time span it was sampled over (no extrapolation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Pass:
    """One stay of one aircraft inside the convoy disk."""

    aircraft: str
    enter_s: float
    exit_s: float
    clipped: bool = False    # starts or ends at the window edge: its true entry or exit is unseen

    @property
    def dwell_s(self) -> float:
        return self.exit_s - self.enter_s


@dataclass(frozen=True)
class Gap:
    """An interval with no aircraft inside the convoy disk."""

    start_s: float
    end_s: float

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


@dataclass(frozen=True)
class Coverage:
    t_from_s: float
    t_to_s: float
    step_s: float
    covered_fraction: float          # share of [t_from_s, t_to_s] with >= 1 aircraft inside r
    gaps: tuple[Gap, ...]
    passes: tuple[Pass, ...]         # every pass that starts in the window, time order
    min_overlap_s: float | None      # smallest handoff overlap (next entry before previous exit); <0 is a gap

    @property
    def longest_gap_s(self) -> float:
        return max((g.duration_s for g in self.gaps), default=0.0)

    def entry_spacing_s(self) -> list[float]:
        """Time between consecutive entries into the disk (by any aircraft), seconds."""
        t = [p.enter_s for p in self.passes if not (p.clipped and p.enter_s <= self.t_from_s)]
        return [b - a for a, b in zip(t, t[1:])]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [i, j) where mask is True."""
    if mask.size == 0:
        return []
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), ends.tolist()))


def measure_coverage(tracks: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]], *,
                     sensor_radius_m: float, t_from_s: float, t_to_s: float,
                     step_s: float = 0.1) -> Coverage:
    """Coverage over [t_from_s, t_to_s] from tracks {name: (time_s, east_m, north_m)}.

    east/north are metres from the convoy centroid. Raises ValueError on an empty window.
    """
    if not t_to_s > t_from_s:
        raise ValueError(f"coverage window: t_to_s ({t_to_s}) must be after t_from_s ({t_from_s})")
    if sensor_radius_m <= 0:
        raise ValueError(f"sensor_radius_m: expected > 0, got {sensor_radius_m}")
    grid = np.arange(t_from_s, t_to_s, step_s)
    any_inside = np.zeros(grid.shape, dtype=bool)
    passes: list[Pass] = []
    for name, (t, e, n) in tracks.items():
        t = np.asarray(t, dtype=float)
        if t.size < 2:
            continue
        order = np.argsort(t, kind="stable")
        t, e, n = t[order], np.asarray(e, float)[order], np.asarray(n, float)[order]
        valid = (grid >= t[0]) & (grid <= t[-1])
        ge = np.interp(grid, t, e)
        gn = np.interp(grid, t, n)
        inside = valid & (np.hypot(ge, gn) <= sensor_radius_m)
        any_inside |= inside
        for i, j in _runs(inside):
            passes.append(Pass(aircraft=name, enter_s=float(grid[i]),
                               exit_s=float(grid[j - 1] + step_s),
                               clipped=(i == 0 or j == grid.size)))
    passes.sort(key=lambda p: p.enter_s)
    gaps = tuple(Gap(float(grid[i]), float(grid[j - 1] + step_s)) for i, j in _runs(~any_inside))
    overlaps = []
    for a, b in zip(passes, passes[1:]):
        # a pass clipped by the window edge says nothing about a handoff
        if not a.clipped and not b.clipped:
            overlaps.append(a.exit_s - b.enter_s)
    return Coverage(
        t_from_s=float(t_from_s), t_to_s=float(t_to_s), step_s=step_s,
        covered_fraction=float(any_inside.mean()) if any_inside.size else 0.0,
        gaps=gaps, passes=tuple(passes),
        min_overlap_s=min(overlaps) if overlaps else None,
    )
