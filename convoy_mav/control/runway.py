"""One runway: when start (as the crew's launcher) takes off an aircraft that is late.

A crew launches from one point on one heading, one aircraft at a time. An aircraft that is late
(`start --delay`, the dry run's `--late`) does not take off whenever its delay ends: it waits
until the runway is free, at least RUNWAY_GAP_FRACTION of the crew's interval from every other
take-off, and the aircraft launched on time keep their times. (ArduPlane SITL, before this:
rnd2026-11's uav1, 114 s late at a 59 s interval, left 4 s before uav3 and climbed 75 m / 0.5 m
from it.)
"""

from __future__ import annotations

RUNWAY_GAP_FRACTION = 0.5    # of the crew's launch interval: the least time between two take-offs


def runway_times(planned_s: dict[str, float], delays_s: dict[str, float], interval_s: float,
                 gap_fraction: float = RUNWAY_GAP_FRACTION) -> dict[str, float]:
    """Take-off time of each aircraft (seconds since T0). Aircraft without a delay take off at
    their planned time; each delayed one, in order of wanted time, at the first time at or after planned + delay that is at least gap_fraction x
    interval_s from every take-off already placed. interval_s <= 0 (all together): planned +
    delay, unchanged."""
    wanted = {n: t + max(0.0, delays_s.get(n, 0.0)) for n, t in planned_s.items()}
    if interval_s <= 0:
        return wanted
    gap = gap_fraction * interval_s
    placed = {n: t for n, t in wanted.items() if delays_s.get(n, 0.0) <= 0}
    for n in sorted((n for n in wanted if n not in placed), key=lambda n: (wanted[n], n)):
        t = wanted[n]
        # move past every take-off too close, until none is: at most one pass per placed aircraft
        for _ in range(len(placed) + 1):
            close = [u for u in placed.values() if abs(u - t) < gap - 1e-9]
            if not close:
                break
            t = max(close) + gap
        placed[n] = t
    return {n: placed[n] for n in planned_s}
