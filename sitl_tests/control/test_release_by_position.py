"""Release by position (control.release): whenever the crew launched it, an aircraft leaves its
hold at its exit point on a pass that lands on its slot's beat (release_s + k * lap)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from convoy_mav.control.release import Hold, HoldRelease, wrap

R, V = 120.0, 22.0
LAP = 2 * math.pi * R / V          # 34.3 s


def _hold(direction: int = 1, release_s: float = 300.0) -> Hold:
    return Hold(name="uav3", center_e_m=-800.0, center_n_m=400.0, radius_m=R, direction=direction, lap_s=LAP,
                exit_e_m=-800.0 + R, exit_n_m=400.0, release_s=release_s, staging_seq=5, release_seq=6,
                airspeed_mps=V, airspeed_min_mps=18.0, airspeed_max_mps=24.0)


def _fly(h: Hold, arrive_s: float, arrive_angle: float, dt: float = 0.2, tau_s: float = 4.0):
    """An aircraft on the hold from arrive_s at arrive_angle, its airspeed following the commands
    with a first-order lag (TECS takes 8-10 s for a step); returns (release time, its pass of E)."""
    hr = HoldRelease(h)
    t, th, v, v_cmd = arrive_s, arrive_angle, V, V
    theta_e = math.atan2(h.exit_n_m - h.center_n_m, h.exit_e_m - h.center_e_m)
    while t < arrive_s + 20 * LAP:
        e, n = h.center_e_m + R * math.cos(th), h.center_n_m + R * math.sin(th)
        step = hr.step(t, e, n, h.staging_seq)
        if step.speed_mps is not None:
            v_cmd = step.speed_mps
        if step.release:
            togo = (h.direction * (theta_e - th)) % (2 * math.pi)
            return t, t + togo * R / v, step
        v += (v_cmd - v) * dt / tau_s
        th += h.direction * v / R * dt
        t += dt
    raise AssertionError("never released")


@pytest.mark.parametrize("direction", [1, -1])
@pytest.mark.parametrize("late_s", [0.0, 7.0, 17.0, -12.0, 120.0])
def test_released_at_its_exit_on_the_beat(direction, late_s):
    h = _hold(direction)
    theta_e = math.atan2(h.exit_n_m - h.center_n_m, h.exit_e_m - h.center_e_m)
    # planned: arrives 150 s before its release at the angle that passes E exactly at release_s;
    # launched late_s late it arrives late_s later at the same point
    arrive = h.release_s - 150.0 + late_s
    angle0 = theta_e - h.direction * (150.0 % LAP) * V / R
    t_rel, t_pass, step = _fly(h, arrive, angle0)
    beat_err = wrap(t_pass - h.release_s, LAP)
    assert abs(beat_err) <= 0.5, (late_s, beat_err)
    assert t_pass >= h.release_s - 0.5         # never before its planned release
    assert abs(t_pass - t_rel) <= 0.7          # sent as it reaches E, not somewhere on the hold
    if late_s >= 120.0:
        assert t_pass > h.release_s + LAP      # it could not make the first beat: a later lap, same slot


@settings(max_examples=40, deadline=None)
@given(arrive_s=st.floats(0.0, 290.0), angle=st.floats(-math.pi, math.pi), direction=st.sampled_from([1, -1]))
def test_any_arrival_is_released_on_a_beat(arrive_s, angle, direction):
    h = _hold(direction)
    _t_rel, t_pass, _ = _fly(h, arrive_s, angle)
    assert abs(wrap(t_pass - h.release_s, LAP)) <= 0.5
    assert t_pass >= h.release_s - 0.5


def test_not_on_its_hold_is_not_judged():
    h = _hold()
    hr = HoldRelease(h)
    assert hr.step(10.0, 0.0, 0.0, h.staging_seq).phase_error_s is None       # far from the hold
    assert hr.step(10.0, h.exit_e_m, h.exit_n_m, 4).phase_error_s is None      # another item


@pytest.mark.parametrize("dt", [0.5, 1.0])
def test_coarse_looks_still_make_the_first_beat(dt):
    # a fleet sped up 25x is looked at every ~0.5 vehicle s: the release must not slip a lap
    h = _hold()
    theta_e = math.atan2(h.exit_n_m - h.center_n_m, h.exit_e_m - h.center_e_m)
    angle0 = theta_e - (150.0 % LAP) * V / R
    t_rel, t_pass, _ = _fly(h, h.release_s - 150.0 + 9.0, angle0, dt=dt)
    assert abs(t_pass - h.release_s) <= 0.5, (t_rel, t_pass)
