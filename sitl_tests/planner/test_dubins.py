"""Single-UAV optimal paths (paper section III) against the paper and a brute-force oracle."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from convoy_mav.planner import (
    global_optimum_dwell,
    is_optimal_entry,
    optimal_dwell,
    optimal_entry_states,
)

from .brute import brute_force_dwell, dwell_of_sequence

R15, R10 = 15.0, 10.0


def _lower(x0, r=R10):
    return x0, -math.sqrt(r * r - x0 * x0)


# --- Fig. 3: R = 15, r = 10, entry heading pi/2 from the lower half ------------------------------
T = R10 ** 2 / R15   # r^2/R = 6.667


@pytest.mark.parametrize("x0, expected", [
    (-9.99, "R"), (-9.0, "R"), (-7.5, "R"), (-T, "R"),            # (-r, -r^2/R]
    (-T + 1e-3, "LR"), (-5.0, "LR"), (-2.0, "LR"), (-1e-3, "LR"),  # (-r^2/R, 0)
    (1e-3, "RL"), (2.0, "RL"), (5.0, "RL"), (T - 1e-3, "RL"),      # (0, r^2/R)
    (T, "L"), (7.5, "L"), (9.0, "L"), (9.99, "L"),                # [r^2/R, r)
])
def test_fig3_optimal_sequence_by_entry_position(x0, expected):
    x, y = _lower(x0)
    res = optimal_dwell(x, y, math.pi / 2, R10, R15)
    if abs(abs(x0) - T) < 1e-12:
        # On the switching surface the one-switch path degenerates into the pure arc (switch at
        # the entry), so both names describe the same path; the dwell must be the pure arc's.
        assert res.sequence in (expected, "LR" if expected == "R" else "RL")
    else:
        assert res.sequence == expected
    assert (res.switch_time is None) == (len(res.sequence) == 1)


def test_fig3_mirror_symmetry_and_switch_on_exit_line():
    """Entries mirrored in x give mirrored paths; every switch lies on the line O-exit (Lemma 3.2)."""
    for x0 in (-6.0, -4.0, -1.0, 1.0, 4.0, 6.0):
        a = optimal_dwell(*_lower(x0), math.pi / 2, R10, R15)
        b = optimal_dwell(*_lower(-x0), math.pi / 2, R10, R15)
        assert a.dwell == pytest.approx(b.dwell, rel=1e-12)
        assert a.sequence == b.sequence[::-1]
        sp, ex = a.switch_point, a.exit_state
        assert abs(sp.x * ex.y - sp.y * ex.x) < 1e-8 * R10 * R10
        # eq. 18: heading at the switch mirrors the exit heading about the exit radial
        psi = math.atan2(ex.y, ex.x)
        diff = (sp.theta - (2 * psi - ex.theta)) % (2 * math.pi)
        assert min(diff, 2 * math.pi - diff) < 1e-9


def test_fig3_dwell_is_continuous_across_the_switching_surface():
    for edge in (-T, T):
        left = optimal_dwell(*_lower(edge - 1e-6), math.pi / 2, R10, R15).dwell
        right = optimal_dwell(*_lower(edge + 1e-6), math.pi / 2, R10, R15).dwell
        assert left == pytest.approx(right, abs=1e-4)


def test_single_arc_dwell_matches_hand_computation():
    """Entry (0, -r) heading north turning right: arc inside is 2R*asin(chord/2R)."""
    # Right turn centre (R, -r); the arc leaves the circle at the mirror of (0,-r) in the line
    # O-centre. Chord = 2 * dist((0,-r), line through O and (R,-r)) = 2 * R*r/sqrt(R^2+r^2).
    chord = 2 * R15 * R10 / math.hypot(R15, R10)
    expected = 2 * R15 * math.asin(chord / (2 * R15))
    from convoy_mav.planner.dubins import single_arc
    assert single_arc(0.0, -R10, math.pi / 2, -1, R10, R15) == pytest.approx(expected, rel=1e-12)


# --- global optimum, Theorem 3.4 and eq. 23 ----------------------------------------------------
@pytest.mark.parametrize("r, R", [(10, 15), (1, 1.0001), (50, 200), (99, 100), (0.1, 1000)])
def test_global_optimum_from_both_optimal_entry_states(r, R):
    best = global_optimum_dwell(r, R)
    assert best == pytest.approx(2 * R * math.asin(r / R))
    for angle in (0.0, 0.7, -2.5, math.pi):
        plus, minus = optimal_entry_states(r, R, angle)
        for s, seq in ((plus, "R"), (minus, "L")):
            res = optimal_dwell(s.x, s.y, s.theta, r, R)
            assert res.dwell == pytest.approx(best, rel=1e-9)
            assert res.sequence == seq           # a single arc: the loiter circle itself
            # the exit is diametrically opposite the entry (chord = diameter)
            assert res.exit_state.x == pytest.approx(-s.x, abs=1e-7 * r)
            assert res.exit_state.y == pytest.approx(-s.y, abs=1e-7 * r)
            assert is_optimal_entry(s.x, s.y, s.theta, r, R)


def test_base_optimal_entries_of_theorem_3_4():
    plus, minus = optimal_entry_states(10, 15, 0.0)
    assert (plus.x, plus.y) == (pytest.approx(-10), pytest.approx(0, abs=1e-12))
    assert plus.theta == pytest.approx(math.asin(10 / 15))
    assert minus.theta == pytest.approx(2 * math.pi - math.asin(10 / 15))


def test_no_entry_beats_the_global_optimum():
    best = global_optimum_dwell(R10, R15)
    for i in range(72):
        psi = i * 2 * math.pi / 72
        for rel in (-1.5, -1.0, -0.3, 0.0, 0.3, 1.0, 1.5):
            th = psi + math.pi + rel
            res = optimal_dwell(R10 * math.cos(psi), R10 * math.sin(psi), th, R10, R15)
            assert res.dwell <= best * (1 + 1e-12)
    assert not is_optimal_entry(-10, 0, 0.3, R10, R15)


# --- input validation ------------------------------------------------------------------------
@pytest.mark.parametrize("args, words", [
    ((0.0, -9.0, math.pi / 2, 10, 15), "convoy circle"),            # inside, not on the circle
    ((0.0, -10.001, math.pi / 2, 10, 15), "convoy circle"),
    ((0.0, -10.0, -math.pi / 2, 10, 15), "into the convoy circle"),  # pointing out
    ((-10.0, 0.0, math.pi / 2, 10, 15), "into the convoy circle"),   # tangent: not feasible
    ((0.0, -10.0, math.pi / 2, 15, 10), "r < R"),
    ((0.0, -10.0, math.pi / 2, -10, 15), "positive"),
    ((0.0, float("nan"), math.pi / 2, 10, 15), "finite"),
])
def test_invalid_entry_states_name_the_condition(args, words):
    with pytest.raises(ValueError, match=words):
        optimal_dwell(*args)


def test_entry_within_tolerance_of_the_circle_is_accepted():
    x, y = _lower(3.0)
    res = optimal_dwell(x * (1 + 5e-7), y * (1 + 5e-7), math.pi / 2, R10, R15)
    assert res.dwell > 0


# --- property test against an independent brute force ------------------------------------------
# ~15 s of CPU alone (30 examples, ~50k simulated paths each; 30 s before brute.simulate dropped the
# paths that had left); under the loaded CI's 4 workers on 2 cores it ran past the default 300 s,
# and a timeout inside an example is reported by hypothesis as a FlakyFailure: a stated 900 s
@pytest.mark.timeout(900)
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(R=st.floats(5.0, 500.0), ratio=st.floats(0.15, 0.95), psi=st.floats(-math.pi, math.pi),
       rel=st.floats(-math.pi / 2 + 0.05, math.pi / 2 - 0.05))
def test_brute_force_never_beats_analytic_and_matches_it(R, ratio, psi, rel):
    r = ratio * R
    x, y = r * math.cos(psi), r * math.sin(psi)
    theta = psi + math.pi + rel          # pointing into the circle
    res = optimal_dwell(x, y, theta, r, R)
    brute, how = brute_force_dwell(x, y, theta, r, R)
    assert brute <= res.dwell + 1e-4 * R, f"brute force {how} beat the analytic {res.sequence}"
    assert brute >= res.dwell - 1e-3 * R, f"analytic {res.sequence} {res.dwell} vs brute {how} {brute}"
    # the analytic path itself, simulated, stays inside for the dwell it claims
    flown = dwell_of_sequence(x, y, theta, r, R, res.sequence, res.switch_time or 0.0)
    assert flown == pytest.approx(res.dwell, abs=2e-3 * R)


def test_eq23_heading_follows_the_rotation():
    """Eq. 23 prints the heading as +-asin(r/R) - angle; rotating Theorem 3.4's base states by
    `angle` gives +-asin(r/R) + angle, and only that reaches the global optimum."""
    r, R, angle = 10.0, 15.0, 0.7
    best = global_optimum_dwell(r, R)
    b = math.asin(r / R)
    px, py = -r * math.cos(angle), -r * math.sin(angle)
    for sign in (1, -1):
        assert optimal_dwell(px, py, sign * b + angle, r, R).dwell == pytest.approx(best, rel=1e-12)
        assert not is_optimal_entry(px, py, sign * b - angle, r, R)
    # as printed, one state is short of the optimum and the other points out of the circle
    assert optimal_dwell(px, py, b - angle, r, R).dwell < best - 1e-3
    with pytest.raises(ValueError, match="point into"):
        optimal_dwell(px, py, -b - angle, r, R)
