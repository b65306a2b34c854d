"""Fleet size (eq. 24), handoff slack, coverage with too few aircraft, R and r from operating data."""

from __future__ import annotations

import math

import pytest

from convoy_mav.planner import (
    coverage,
    fleet_size,
    fleet_sizing,
    fleet_sizing_times,
    footprint_radius_m,
    turn_radius_m,
)


@pytest.mark.parametrize("r, R, n", [
    (10, 15, 5),          # pi / asin(2/3) = 4.305
    (1, 2, 6),            # asin(1/2) = pi/6 exactly -> 6
    (99, 100, 3),         # asin(0.99) = 1.429 -> 2.199
    (50, 200, 13),        # pi / 0.2527 = 12.43
    (1, 1000, 3142),      # pi / 0.001 = 3141.59
    (15, 15, 1),          # r >= R: one UAV circling the convoy
    (20, 15, 1),
])
def test_fleet_size_eq24(r, R, n):
    assert fleet_size(r, R) == n


@pytest.mark.parametrize("k", [2, 3, 4, 5, 6, 7, 8, 12, 20])
def test_exact_integer_ratios_do_not_round_up(k):
    R = 137.0
    r = R * math.sin(math.pi / k)      # pi / asin(r/R) = k up to rounding
    if r >= R:                          # k = 2 means r = R: a single UAV
        assert fleet_size(r, R) == 1
        return
    fs = fleet_sizing(r, R, speed_mps=20.0)
    assert fs.n == k
    assert fs.slack_s == 0.0
    # one part per million either side decides between k and k+1
    assert fleet_size(r * (1 + 1e-6), R) == k
    assert fleet_size(r * (1 - 1e-6), R) == k + 1


def test_sin_pi_over_4_gives_four():
    assert fleet_size(math.sin(math.pi / 4), 1.0) == 4
    assert fleet_size(math.sqrt(2) / 2 * 150.0, 150.0) == 4


def test_slack_and_handoff_margin_raise_n():
    # r = 10, R = 15 at 1 m/s: dwell 2*15*asin(2/3) = 21.8918 s, lap 30*pi = 94.2478 s
    dwell, lap = 30 * math.asin(2 / 3), 30 * math.pi
    fs = fleet_sizing(10, 15)
    assert (fs.n, fs.dwell_s, fs.lap_s) == (5, pytest.approx(dwell), pytest.approx(lap))
    assert fs.slack_s == pytest.approx(dwell - lap / 5)           # 3.0422 s
    assert fleet_size(10, 15, handoff_margin_s=3.0) == 5
    assert fleet_size(10, 15, handoff_margin_s=3.1) == 6            # slack with 6: 6.184 s
    assert fleet_size(10, 15, handoff_margin_s=10.0) == math.ceil(lap / (dwell - 10.0))
    # the margin is in seconds at the given speed: at 5 m/s slack shrinks five-fold
    assert fleet_sizing(10, 15, speed_mps=5.0).slack_s == pytest.approx((dwell - lap / 5) / 5)
    assert fleet_size(10, 15, speed_mps=5.0, handoff_margin_s=0.7) == 6
    # at an exact integer any positive margin needs one more aircraft
    assert fleet_size(math.sin(math.pi / 4), 1.0, handoff_margin_s=1e-6) == 5


def test_margin_longer_than_dwell_is_refused():
    with pytest.raises(ValueError, match="handoff_margin_s"):
        fleet_sizing(10, 15, handoff_margin_s=22.0)


def test_fleet_sizing_times_tolerates_rounding_at_integers():
    fs = fleet_sizing_times(60.0, 20.0 * (1 + 1e-12))
    assert fs.n == 3 and fs.slack_s == 0.0
    assert fleet_sizing_times(60.0, 19.9).n == 4


def test_coverage_with_too_few_aircraft():
    dwell, lap = 30 * math.asin(2 / 3), 30 * math.pi
    c = coverage(3, lap, dwell)
    assert c.covered_fraction == pytest.approx(3 * math.asin(2 / 3) / math.pi)   # 0.6968
    assert c.gap_s == pytest.approx(lap / 3 - dwell)                             # 9.524 s
    assert c.gaps_per_lap == 3
    assert c.slots == pytest.approx((0.0, lap / 3, 2 * lap / 3))
    full = coverage(5, lap, dwell)
    assert (full.covered_fraction, full.gap_s, full.gaps_per_lap) == (1.0, 0.0, 0)
    assert full.slack_s == pytest.approx(dwell - lap / 5)
    one = coverage(1, lap, dwell)
    assert one.covered_fraction == pytest.approx(dwell / lap)


def test_turn_radius_from_speed_and_bank():
    # 22 m/s at 35 deg: 484 / (9.80665 * 0.7002075382) = 70.485 m
    assert turn_radius_m(22.0, 35.0) == pytest.approx(484 / (9.80665 * 0.7002075382), rel=1e-9)
    assert turn_radius_m(22.0, 35.0) == pytest.approx(70.485, abs=1e-3)
    assert turn_radius_m(30.0, 45.0) == pytest.approx(900 / 9.80665)
    for bad in (0.0, 90.0, 95.0, -10.0):
        with pytest.raises(ValueError, match="bank_deg"):
            turn_radius_m(22.0, bad)
    with pytest.raises(ValueError, match="airspeed_mps"):
        turn_radius_m(0.0, 30.0)


def test_camera_footprint():
    assert footprint_radius_m(100.0, 80.0) == pytest.approx(83.909963, abs=1e-6)   # 100 tan 40
    assert footprint_radius_m(100.0, 90.0) == pytest.approx(100.0)
    with pytest.raises(ValueError, match="fov_deg"):
        footprint_radius_m(100.0, 180.0)
    with pytest.raises(ValueError, match="altitude_agl_m"):
        footprint_radius_m(-5.0, 60.0)
