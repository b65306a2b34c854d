"""Protection circles (section IV, Fig. 4): geometry, phases, timing, layers, radius margins."""

from __future__ import annotations

import math

import pytest

from convoy_mav.planner import (
    chord_half_angle,
    fleet_size,
    global_optimum_dwell,
    is_optimal_entry,
    protection_circles,
    radius_margin,
)

R, r, V = 150.0, 80.0, 22.0
N = fleet_size(r, R)      # pi / asin(80/150) = 5.58 -> 6
D = math.sqrt(R * R - r * r)


def _inside_count(pc, t, speed=V):
    """Aircraft inside the convoy disk at time t (still air: angle advances at V/R)."""
    n = 0
    for s in pc.slots:
        turn = 1 if s.direction == "ccw" else -1
        a = s.phase_rad + turn * speed * t / s.radius_m
        n += math.hypot(s.center_e_m + s.radius_m * math.cos(a), s.center_n_m + s.radius_m * math.sin(a)) <= pc.r_m + 1e-9
    return n


@pytest.mark.parametrize("direction", ["ccw", "cw"])
def test_shared_circle_geometry_and_entries(direction):
    pc = protection_circles(r, R, N, airspeed_mps=V, direction=direction, gamma_rad=0.4)
    assert pc.center_dist_m == pytest.approx(D)
    assert N == 6
    turn = 1 if direction == "ccw" else -1
    for s in pc.slots:
        assert math.hypot(s.center_e_m, s.center_n_m) == pytest.approx(D)
        # entry on the convoy circle, at an end of the diameter perpendicular to the centre direction
        assert math.hypot(s.entry_e_m, s.entry_n_m) == pytest.approx(r)
        assert s.entry_e_m * s.center_e_m + s.entry_n_m * s.center_n_m == pytest.approx(0.0, abs=1e-6)
        # and it is an optimal entry state of eq. 23 (heading included)
        assert is_optimal_entry(s.entry_e_m, s.entry_n_m, s.entry_theta_rad, r, R, tol=1e-9)
        # the entry heading turns the aircraft into the convoy disk
        assert (s.entry_e_m * math.cos(s.entry_theta_rad) + s.entry_n_m * math.sin(s.entry_theta_rad)) < 0
        assert s.dwell_s == pytest.approx(global_optimum_dwell(r, R) / V)
        assert s.direction == direction
    lap = 2 * math.pi * R / V
    assert pc.lap_s == pytest.approx(lap)
    assert [s.entry_offset_s for s in pc.slots] == pytest.approx([i * lap / N for i in range(N)])
    # phases step back by 2 pi / N along the direction of flight
    for a, b in zip(pc.slots, pc.slots[1:]):
        assert ((a.phase_rad - b.phase_rad) * turn) % (2 * math.pi) == pytest.approx(2 * math.pi / N)
    # spacing along the shared circle is the chord 2R sin(pi/N)
    assert pc.min_separation_m == pytest.approx(2 * R * math.sin(math.pi / N), rel=1e-3)
    assert pc.slack_s == pytest.approx(global_optimum_dwell(r, R) / V - lap / N)
    assert pc.covered_fraction == 1.0


def test_shared_circle_covers_continuously_in_time():
    pc = protection_circles(r, R, N, airspeed_mps=V)
    samples = [i * pc.lap_s / 3000 for i in range(6000)]
    assert all(_inside_count(pc, t) >= 1 for t in samples)
    # each entry happens at its offset
    for s in pc.slots:
        turn = 1
        a = s.phase_rad + turn * V * s.entry_offset_s / R
        x, y = s.center_e_m + R * math.cos(a), s.center_n_m + R * math.sin(a)
        assert (x, y) == (pytest.approx(s.entry_e_m, abs=1e-6), pytest.approx(s.entry_n_m, abs=1e-6))


def test_too_few_aircraft_leave_the_gaps_the_plan_states():
    k = 4
    pc = protection_circles(r, R, k, airspeed_mps=V)
    expected = k * math.asin(r / R) / math.pi
    assert pc.covered_fraction == pytest.approx(expected)            # 0.7165
    assert pc.gap_s == pytest.approx(pc.lap_s / k - global_optimum_dwell(r, R) / V)
    steps = 40000
    seen = sum(_inside_count(pc, i * pc.lap_s / steps) >= 1 for i in range(steps)) / steps
    assert seen == pytest.approx(expected, abs=2e-4)


def test_rotated_layout_spreads_circles_and_layers_them():
    pc = protection_circles(r, R, N, airspeed_mps=V, layout="rotated", gamma_rad=0.0, layer_spacing_m=25.0)
    bearings = sorted(math.atan2(s.center_n_m, s.center_e_m) % (2 * math.pi) for s in pc.slots)
    assert [b2 - b1 for b1, b2 in zip(bearings, bearings[1:])] == pytest.approx([2 * math.pi / N] * (N - 1))
    # every pair of circles crosses (centres closer than 2R), so every circle has its own layer
    assert sorted(s.layer for s in pc.slots) == list(range(N))
    # aircraft on rotated circles keep a constant offset: the centre-to-centre vector
    chord = 2 * D * math.sin(math.pi / N)
    assert pc.min_separation_m == pytest.approx(math.hypot(chord, 25.0), rel=1e-3)
    assert all(_inside_count(pc, i * pc.lap_s / 2000) >= 1 for i in range(2000))


def test_wide_sensor_one_circle_over_the_convoy():
    pc = protection_circles(200.0, 100.0, 1, airspeed_mps=V)
    s = pc.slots[0]
    assert (s.center_e_m, s.center_n_m) == (0.0, 0.0)
    assert pc.slack_s == math.inf and pc.covered_fraction == 1.0 and pc.gap_s == 0.0
    m = radius_margin(pc, airspeed_mps=V)
    assert (m.delta_min_m, m.delta_max_m) == (-100.0, 100.0)


def test_chord_half_angle_geometry():
    assert chord_half_angle(R, D, r) == pytest.approx(math.asin(r / R))
    assert chord_half_angle(50.0, 10.0, 100.0) == math.pi          # circle wholly inside
    assert chord_half_angle(50.0, 500.0, 100.0) == 0.0             # misses the disk
    assert chord_half_angle(500.0, 10.0, 100.0) == 0.0             # encloses the disk


@pytest.mark.parametrize("k", [6, 7, 9])
def test_flown_radius_margin_matches_the_closed_form(k):
    """beta(R') = pi/k at R' = d cos(pi/k) +- sqrt(r^2 - d^2 sin^2(pi/k)) (still air)."""
    pc = protection_circles(r, R, k, airspeed_mps=V)
    m = radius_margin(pc, airspeed_mps=V, tol_m=1e-4)
    s = math.sqrt(r * r - (D * math.sin(math.pi / k)) ** 2)
    hi = D * math.cos(math.pi / k) + s - R
    lo = D * math.cos(math.pi / k) - s - R
    assert m.delta_max_m == pytest.approx(hi, abs=2e-4)
    assert m.delta_min_m == pytest.approx(max(lo, -R / 2), abs=2e-4)
    assert m.delta_min_m < 0 < m.delta_max_m
    # just outside the margin the flown circle's chord is shorter than pi/k
    assert chord_half_angle(R + m.delta_max_m + 0.01, D, r) < math.pi / k


def test_exact_integer_plan_has_no_radius_margin_upwards():
    Rx = 150.0
    rx = Rx * math.sin(math.pi / 4)
    pc = protection_circles(rx, Rx, 4, airspeed_mps=V)
    assert pc.slack_s == 0.0
    m = radius_margin(pc, airspeed_mps=V, tol_m=1e-4)
    assert m.delta_max_m == pytest.approx(0.0, abs=2e-4)
    short = protection_circles(rx, Rx, 3, airspeed_mps=V)
    assert radius_margin(short, airspeed_mps=V).delta_max_m is None


def test_invalid_arguments():
    with pytest.raises(ValueError, match="layout"):
        protection_circles(r, R, 3, layout="ring")
    with pytest.raises(ValueError, match="direction"):
        protection_circles(r, R, 3, direction="left")
    with pytest.raises(ValueError, match="at least one"):
        protection_circles(r, R, 0)


def test_radius_margin_keeping_a_handoff_slack():
    k, keep = 7, 1.0
    pc = protection_circles(r, R, k, airspeed_mps=V)
    plain = radius_margin(pc, airspeed_mps=V, tol_m=1e-4)
    m = radius_margin(pc, airspeed_mps=V, tol_m=1e-4, min_slack_s=keep)
    assert 0 < m.delta_max_m < plain.delta_max_m
    assert plain.delta_min_m <= m.delta_min_m < 0       # both may stop at the -R/2 search limit
    Rf = R + m.delta_max_m
    # still air, spacing kept in angle: slack = R' (2 beta' - 2 pi / k) / V
    slack = Rf * (2 * chord_half_angle(Rf, D, r) - 2 * math.pi / k) / V
    assert slack == pytest.approx(keep, abs=1e-3)
