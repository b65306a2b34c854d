"""What the convoy gets when slots are not flown (control.missing), against the paper's numbers."""

import math

import pytest

from convoy_mav.control.missing import empty_slots
from convoy_mav.planner.fleet import fleet_size


def paper(R=15.0, r=10.0, v=1.0):
    n = fleet_size(r, R, speed_mps=v)
    lap = 2 * math.pi * R / v
    dwell = 2 * R * math.asin(r / R) / v
    return n, lap, dwell


def test_full_fleet_is_covered():
    n, lap, dwell = paper()
    e = empty_slots(lap, dwell, n, n, set())
    assert e.gap_per_lap_s == 0 and e.covered == 1.0 and e.bound == 1.0


def test_one_empty_slot_of_the_papers_fleet():
    # R = 15, r = 10 (Fig. 3): N = ceil(pi / asin(2/3)) = 5; one slot empty leaves 2 spacings
    # between two aircraft, minus one dwell, unwatched
    n, lap, dwell = paper()
    assert n == 5
    e = empty_slots(lap, dwell, n, n, {2})
    assert e.gap_per_lap_s == pytest.approx(2 * lap / n - dwell)
    assert e.covered == pytest.approx(1 - (2 * lap / n - dwell) / lap)
    assert e.bound == pytest.approx(4 * dwell / lap)          # 4 x asin(2/3) / pi = 0.93
    assert e.bound == pytest.approx(4 * math.asin(2 / 3) / math.pi)
    assert e.covered < e.bound                                # re-spaced would do better
    assert "k < N" in e.sentence()


def test_a_spare_on_the_circle_keeps_the_bound():
    n, lap, dwell = paper()
    e = empty_slots(lap, dwell, n + 1, n, {0})
    assert e.flying == n and e.bound == 1.0
    # n + 1 slots, one empty: 2 x lap / 6 - dwell = 20.9 - 16.4 > 0: a gap until re-spaced
    assert e.gap_per_lap_s == pytest.approx(2 * lap / (n + 1) - dwell)
    assert "spaced evenly would cover it" in e.sentence()


def test_adjacent_empty_slots_make_one_longer_gap():
    n, lap, dwell = paper()
    e = empty_slots(lap, dwell, n, n, {1, 2})
    assert e.gap_per_lap_s == pytest.approx(3 * lap / n - dwell)


def test_nobody_flying():
    e = empty_slots(100.0, 10.0, 3, 3, {0, 1, 2})
    assert e.covered == 0.0 and e.bound == 0.0
