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


@pytest.mark.parametrize("blind", [(-0.7, 0.3), (-1.0, 0.3), (-0.6, 0.1)])
def test_a_ground_stall_over_the_exit_does_not_cost_a_lap(blind):
    """No look from `blind[0]` to `blind[1]` s about the pass of E (a ground loop stalled: CI,
    0.1 s of wall at 25x): an aircraft on its beat goes at the first look after E, within the
    release tolerance, not a hold lap later (it joined 100 s late and the window caught it
    still phasing; CI 2026-12-20)."""
    h = _hold()
    hr = HoldRelease(h)
    theta_e = math.atan2(h.exit_n_m - h.center_n_m, h.exit_e_m - h.center_e_m)
    t, th = h.release_s - 2 * LAP - 0.3 * R / V, theta_e - 0.3     # its passes of E on the beat
    while t < h.release_s + 2 * LAP:
        seen = not (h.release_s + blind[0] < t < h.release_s + blind[1])
        if seen:
            e, n = h.center_e_m + R * math.cos(th), h.center_n_m + R * math.sin(th)
            step = hr.step(t, e, n, h.staging_seq)
            if step.release:
                break
        th += h.direction * V / R * 0.2
        t += 0.2
    else:
        raise AssertionError("not released on its first beat")
    assert h.release_s <= t <= h.release_s + blind[1] + 0.25, t      # the first look after E
    assert hr.extra == 0


def test_a_pass_missed_by_more_than_the_tolerance_waits_a_lap():
    h = _hold()
    hr = HoldRelease(h)
    theta_e = math.atan2(h.exit_n_m - h.center_n_m, h.exit_e_m - h.center_e_m)
    t, th = h.release_s - 2 * LAP - 0.3 * R / V, theta_e - 0.3
    released_at = None
    while t < h.release_s + 2 * LAP:
        if not (h.release_s - 0.8 < t < h.release_s + 0.8):     # blind until 0.8 s past E
            e, n = h.center_e_m + R * math.cos(th), h.center_n_m + R * math.sin(th)
            if hr.step(t, e, n, h.staging_seq).release:
                released_at = t
                break
        th += h.direction * V / R * 0.2
        t += 0.2
    assert released_at is not None and released_at > h.release_s + LAP - 1.0, released_at


def _wind_hold(we: float, wn: float, direction: int = 1, release_s: float = 300.0) -> Hold:
    """A hold flown at V through the air in wind (we, wn) m/s: its lap from the groundspeed."""
    h0 = Hold(name="uav3", center_e_m=-800.0, center_n_m=400.0, radius_m=R, direction=direction, lap_s=LAP,
              exit_e_m=-800.0 + R, exit_n_m=400.0, release_s=release_s, staging_seq=5, release_seq=6,
              airspeed_mps=V, airspeed_min_mps=18.0, airspeed_max_mps=24.0, wind_e_mps=we, wind_n_mps=wn,
              tas_mps=V)
    lap = _ground_lap(h0, V)
    return Hold(**{**h0.__dict__, "lap_s": lap, "beat_s": lap})


def _gs(h: Hold, th: float, v: float) -> float:
    te, tn = -h.direction * math.sin(th), h.direction * math.cos(th)
    along = h.wind_e_mps * te + h.wind_n_mps * tn
    cross = h.wind_e_mps * tn - h.wind_n_mps * te
    return along + math.sqrt(v * v - cross * cross)


def _ground_lap(h: Hold, v: float, n: int = 20000) -> float:
    return sum(R * (2 * math.pi / n) / _gs(h, (i + 0.5) * 2 * math.pi / n, v) for i in range(n))


@pytest.mark.parametrize("wind", [(6.1, -2.2), (0.0, 7.0), (-5.0, -4.0)])
def test_in_wind_the_phase_is_steady_round_the_hold_and_the_release_on_the_beat(wind):
    # lab cell rnd2026-01 (6.5 m/s): timed as a uniform turn, a holding aircraft's phase swung
    # +-3 s round each lap and its release was chased for laps
    h = _wind_hold(*wind)
    hr = HoldRelease(h)
    theta_e = math.atan2(h.exit_n_m - h.center_n_m, h.exit_e_m - h.center_e_m)
    phases, t, th = [], 100.0, theta_e + 1.0
    while t < 100.0 + 2 * h.lap_s:              # no speed change: the planned airspeed throughout
        e, n = h.center_e_m + R * math.cos(th), h.center_n_m + R * math.sin(th)
        st_ = hr.step(t, e, n, h.staging_seq)
        if st_.phase_error_s is not None and hr.settled:
            phases.append(st_.phase_error_s)
        th += h.direction * _gs(h, th, V) / R * 0.1
        t += 0.1
    assert max(phases) - min(phases) <= 0.1, (min(phases), max(phases))


@pytest.mark.parametrize("late_s", [0.0, 13.0, 100.0])
def test_in_wind_a_late_launch_is_released_on_the_beat(late_s):
    h = _wind_hold(6.1, -2.2)
    hr = HoldRelease(h)
    theta_e = math.atan2(h.exit_n_m - h.center_n_m, h.exit_e_m - h.center_e_m)
    t, th, v, v_cmd = h.release_s - 150.0 + late_s, theta_e + 2.0, V, V
    while True:
        e, n = h.center_e_m + R * math.cos(th), h.center_n_m + R * math.sin(th)
        step = hr.step(t, e, n, h.staging_seq)
        if step.speed_mps is not None:
            v_cmd = step.speed_mps
        if step.release:
            break
        v += (v_cmd - v) * 0.2 / 4.0
        th += h.direction * _gs(h, th, v) / R * 0.2
        t += 0.2
        assert t < h.release_s + 20 * h.lap_s, "never released"
    # where it is now, as time at the planned airspeed to E, against the beat (the ground lap)
    togo = (h.direction * (theta_e - th)) % (2 * math.pi)
    t_pass = t + h.time_to_go_s(th, togo)
    assert abs(wrap(t_pass - h.release_s, h.lap_s)) <= 0.5 + 0.2


def test_never_released_far_off_the_beat_after_the_extra_laps():
    h = _hold()
    hr = HoldRelease(h, max_extra_laps=0, release_tolerance_s=0.5, safe_tolerance_s=1.5)
    theta_e = math.atan2(h.exit_n_m - h.center_n_m, h.exit_e_m - h.center_e_m)
    # a pass of E 5 s after the beat, looked at as it reaches E: no airspeed to phase with
    t = h.release_s + 5.0 - 3.0
    th = theta_e - h.direction * 3.0 * V / R
    released = []
    for _ in range(200):
        e, n = h.center_e_m + R * math.cos(th), h.center_n_m + R * math.sin(th)
        released.append(hr.step(t, e, n, h.staging_seq).release)
        th += h.direction * V / R * 0.05
        t += 0.05
    assert not any(released)
