"""Coverage measurement against tracks whose answer is known in closed form (the paper's limit cycle)."""

import math

import numpy as np
import pytest

from convoy_mav.dryrun.coverage import measure_coverage


def circle_track(R, r, phase0, t, speed=1.0, ccw=True):
    """Exact limit-cycle track: circle of radius R, centre sqrt(R^2-r^2) from the origin (paper Sec. IV)."""
    d = math.sqrt(R * R - r * r)
    w = speed / R * (1 if ccw else -1)
    a = phase0 + w * t
    return t, d + R * np.cos(a), R * np.sin(a)


def test_single_aircraft_covers_asin_fraction():
    # One UAV on the optimal circle is inside for 2R*asin(r/R) of every 2*pi*R (eq. 23/24).
    R, r = 15.0, 10.0
    t = np.arange(0, 2 * math.pi * R * 20, 0.05)
    cov = measure_coverage({"a": circle_track(R, r, 0.0, t)}, sensor_radius_m=r,
                           t_from_s=0, t_to_s=t[-1], step_s=0.01)
    assert cov.covered_fraction == pytest.approx(math.asin(r / R) / math.pi, abs=2e-3)
    dwell = [p.dwell_s for p in cov.passes if p.enter_s > 0 and p.exit_s < t[-1]]
    assert np.allclose(dwell, 2 * R * math.asin(r / R), atol=0.03)


@pytest.mark.parametrize("n,expect_full", [(4, True), (3, False)])
def test_n_aircraft_spaced_period_over_n(n, expect_full):
    # R=15, r=10: N = ceil(pi/asin(2/3)) = 5... use r/R = sin(pi/4): N = 4 exactly covers, 3 cannot.
    R = 100.0
    r = R * math.sin(math.pi / 4) + 0.5   # a hair above the exact-integer case: 4 overlap slightly
    lap = 2 * math.pi * R
    t = np.arange(0, lap * 5, 0.1)
    tracks = {f"u{i}": circle_track(R, r, -2 * math.pi * i / n, t) for i in range(n)}
    cov = measure_coverage(tracks, sensor_radius_m=r, t_from_s=lap, t_to_s=lap * 4, step_s=0.05)
    if expect_full:
        assert cov.covered_fraction == 1.0
        assert cov.gaps == ()
        assert cov.min_overlap_s is not None and cov.min_overlap_s > 0
        assert np.allclose(cov.entry_spacing_s(), lap / n, atol=0.1)
    else:
        assert cov.covered_fraction == pytest.approx(3 * math.asin(r / R) / math.pi, abs=5e-3)
        assert cov.longest_gap_s == pytest.approx(lap / 3 - 2 * R * math.asin(r / R), abs=0.2)


def test_track_outside_its_span_does_not_count():
    t = np.array([0.0, 10.0])
    cov = measure_coverage({"a": (t, np.zeros(2), np.zeros(2))}, sensor_radius_m=5,
                           t_from_s=0, t_to_s=20, step_s=0.5)
    assert cov.covered_fraction == pytest.approx(0.5, abs=0.03)
    assert cov.longest_gap_s == pytest.approx(9.5, abs=0.6)


def test_empty_window_is_an_error():
    with pytest.raises(ValueError, match="t_to_s"):
        measure_coverage({}, sensor_radius_m=5, t_from_s=10, t_to_s=10)
