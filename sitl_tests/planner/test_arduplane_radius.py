"""The flown-radius margin against a real ArduPlane SITL loiter (data/arduplane).

ArduPlane flew NAV_LOITER_UNLIM with 150 m commanded as a circle of about 158 m about the same
centre. The planner's robustness margin says over which flown-radius error a plan still covers;
here the real track decides: the fraction of time it spends within r of a convoy placed where
the plan would put it (d = sqrt(R^2 - r^2) from the centre) is measured and compared with the
commanded-radius and flown-radius predictions, and with what k evenly spaced aircraft need.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from convoy_mav.planner import chord_half_angle, protection_circles, radius_margin

from .real_logs import settled_track

LOG = "arduplane-loiter-ccw150.tlog"
R_CMD = 150.0


@pytest.fixture(scope="module")
def flown():
    tr = settled_track(LOG, 200.0)          # the last 200 s: settled on the circle
    e, n = tr["east_m"], tr["north_m"]
    # Least-squares circle (Kasa): x^2 + y^2 = 2ax + 2by + c. The README's "700 m north" centre
    # is off by about a metre from where the aircraft actually circled; use the fitted one.
    A = np.column_stack([2 * e, 2 * n, np.ones_like(e)])
    (a, b, _c), *_ = np.linalg.lstsq(A, e * e + n * n, rcond=None)
    assert math.hypot(a, b) < 3.0
    return e - a, n - b


def _fraction_inside(e, n, r, d, bearing_rad):
    cx, cy = d * math.cos(bearing_rad), d * math.sin(bearing_rad)
    return float(np.mean(np.hypot(e - cx, n - cy) <= r))


def test_real_loiter_is_wider_than_commanded(flown):
    e, n = flown
    rad = np.hypot(e, n)
    assert rad.mean() == pytest.approx(158.1, abs=0.5)      # README: 158.1 (157.5-158.5)
    assert rad.std() < 0.5                                  # steady on its circle


@pytest.mark.parametrize("r, k, covers", [
    (120.0, 4, True),       # margin +15.4 m: the 8 m wider real circle still covers
    (107.2, 4, False),      # r/R just above sin(pi/4): margin ~ +1 m, the real circle leaves gaps
])
def test_margin_predicts_what_the_real_track_does(flown, r, k, covers):
    e, n = flown
    R_flown = float(np.hypot(e, n).mean())
    d = math.sqrt(R_CMD ** 2 - r ** 2)
    pc = protection_circles(r, R_CMD, k, airspeed_mps=22.0)
    assert pc.slack_s >= 0                                  # the commanded circle covers
    m = radius_margin(pc, airspeed_mps=22.0, tol_m=1e-3)
    assert bool(m.delta_max_m >= R_flown - R_CMD) is covers    # the planner's verdict
    # the real track, convoy placed at four bearings round the loiter centre
    frac = np.mean([_fraction_inside(e, n, r, d, b) for b in (0.0, math.pi / 2, math.pi, 1.5 * math.pi)])
    predicted_flown = chord_half_angle(R_flown, d, r) / math.pi
    predicted_cmd = math.asin(r / R_CMD) / math.pi
    assert frac == pytest.approx(predicted_flown, abs=0.004)
    assert frac < predicted_cmd - 0.01                      # the wider circle dwells less
    # k aircraft spaced evenly in angle on that track cover continuously iff k * frac >= 1
    assert bool(k * frac >= 1.0) is covers
