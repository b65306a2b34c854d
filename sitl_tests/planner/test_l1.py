"""planner.l1.settled_circle: where ArduPlane's L1 circle law settles, in still air and in wind
(the SITL side: sitl_tests/fidelity/test_wind_loiter.py)."""

from __future__ import annotations

import math

import pytest

from convoy_mav.planner.l1 import settled_circle
from convoy_mav.planner.loiter import LoiterModel

SITL = dict(period_s=15.0, damping=0.75, turn_efficiency=0.75, roll_tau_s=0.25, roll_limit_deg=65.0)


@pytest.mark.parametrize("aim", [120.0, 176.7, 250.0])
def test_still_air_matches_the_closed_form(aim):
    c = settled_circle(aim, 22.2, 0.0, -1, **SITL)
    m = LoiterModel(tas_mps=22.2, l1_period_s=15.0, turn_efficiency=0.75, turn_efficiency_ref_mps=0.0)
    assert math.hypot(c.along_m, c.across_m) < 0.01
    assert c.radius_m == pytest.approx(m.settled_m(aim), abs=0.15)      # k (Kx e + V^2/r) = V^2/r


def test_wind_moves_the_circle_across_the_wind_mirrored_by_the_turn_direction():
    ccw = settled_circle(176.7, 22.2, 6.0, -1, **SITL)
    cw = settled_circle(176.7, 22.2, 6.0, 1, **SITL)
    # counter-clockwise: to the right of the downwind direction; clockwise: to its left
    assert ccw.across_m < -2.0 and cw.across_m > 2.0
    assert ccw.across_m == pytest.approx(-cw.across_m, abs=0.01)
    assert ccw.along_m == pytest.approx(cw.along_m, abs=0.01) and 0.0 < ccw.along_m < 2.0
    assert ccw.radius_m == pytest.approx(cw.radius_m, abs=0.01)
    calm = settled_circle(176.7, 22.2, 0.0, -1, **SITL)
    assert 0.1 < ccw.radius_m - calm.radius_m < 1.0                     # a little wider in wind


def test_the_offset_is_the_settling_offset_pushed_out_downwind():
    """About e * 2 W / V across the wind, e the still-air settling offset: growing with the wind and
    with NAVL1_PERIOD (a softer PD settles further out), gone when the airframe turns with all
    the demanded acceleration (k = 1: no settling offset)."""
    def off(**kw):
        c = settled_circle(176.7, 22.2, kw.pop("w", 6.0), -1, **{**SITL, **kw})
        return math.hypot(c.along_m, c.across_m)
    e = settled_circle(176.7, 22.2, 0.0, -1, **SITL).radius_m - 176.7
    assert off(w=6.0) == pytest.approx(e * 2 * 6.0 / 22.2, rel=0.25)
    assert off(w=2.0) < off(w=4.0) < off(w=6.0)
    assert off(period_s=17.0) > off() + 0.5
    assert off(turn_efficiency=1.0) < 0.3


def test_loiter_model_uses_it_only_for_ardupilot_in_wind():
    m = LoiterModel(tas_mps=22.2, l1_period_s=15.0, roll_tau_s=0.25, roll_limit_deg=65.0, wind_mps=6.0)
    assert m.center_offset_m(175.0, clockwise=False)[1] < -2.0
    assert m.flown_m(175.0) > LoiterModel(tas_mps=22.2, l1_period_s=15.0).flown_m(175.0)
    # the command for a flown radius inverts flown_m, wind included
    assert abs(m.flown_m(m.command_for(182.0)) - 182.0) <= 0.6
    px4 = LoiterModel(autopilot="px4", wind_mps=6.0)
    assert px4.center_offset_m(150.0, clockwise=True) == (0.0, 0.0) and px4.flown_m(150.0) == 150.0
