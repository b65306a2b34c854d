"""Wind: groundspeed round the circle, dwell placement, and fleet sizing from dwell and lap TIME."""

from __future__ import annotations

import math

import pytest

from convoy_mav.plan import make_plan
from convoy_mav.planner import (
    CircleTrack,
    chord_timing,
    groundspeed_mps,
    upwind_gamma,
    wind_vector_mps,
)
from convoy_mav.scenario import parse_scenario


def simpson(f, a, b, n=2000):
    """Composite Simpson's rule (an integrator independent of the planner's Gauss-Legendre)."""
    h = (b - a) / n
    s = f(a) + f(b)
    for i in range(1, n):
        s += (4 if i % 2 else 2) * f(a + i * h)
    return s * h / 3


def test_wind_vector_points_downwind():
    e, n = wind_vector_mps(10.0, 270.0)      # from the west: air moves east
    assert (e, n) == (pytest.approx(10.0), pytest.approx(0.0, abs=1e-12))
    e, n = wind_vector_mps(4.0, 0.0)         # from the north: air moves south
    assert (e, n) == (pytest.approx(0.0, abs=1e-12), pytest.approx(-4.0))


def test_groundspeed_head_tail_cross():
    V, W = 20.0, 5.0
    assert groundspeed_mps(0.0, V, W, 0.0) == pytest.approx(V + W)            # tailwind
    assert groundspeed_mps(math.pi, V, W, 0.0) == pytest.approx(V - W)        # headwind
    assert groundspeed_mps(math.pi / 2, V, W, 0.0) == pytest.approx(math.sqrt(V * V - W * W))
    # the air-relative velocity has magnitude V in every direction
    for th in (0.3, 1.7, 4.0):
        vg = groundspeed_mps(th, V, 3.0, -4.0)
        assert math.hypot(vg * math.cos(th) - 3.0, vg * math.sin(th) + 4.0) == pytest.approx(V)


def test_still_air_track_is_uniform():
    trk = CircleTrack(10.0, -5.0, 100.0, -1, 20.0)
    assert trk.lap_s == pytest.approx(2 * math.pi * 100 / 20, rel=1e-12)
    assert trk.time_s(1.0, 0.5) == pytest.approx(100 * 0.5 / 20, rel=1e-12)
    assert trk.angle_after(1.0, 2.5) == pytest.approx((1.0 - 2.5 * 20 / 100) % (2 * math.pi))


def test_lap_time_against_the_elliptic_integral():
    # 1/vg = (sqrt(V^2 - W^2 sin^2) - W cos)/(V^2 - W^2); the cos term vanishes over a lap, so
    # lap = 4 V R E(k)/(V^2 - W^2), k = W/V. V = 20, W = 10, R = 100: E(1/2) = 1.4674622093394
    # (tabulated), lap = 8000 * 1.46746220934 / 300 = 39.13232558 s (still air: 31.4159 s).
    for direction in (1, -1):
        trk = CircleTrack(0.0, 0.0, 100.0, direction, 20.0, *wind_vector_mps(10.0, 123.0))
        assert trk.lap_s == pytest.approx(39.13232558, abs=1e-7)


def test_time_round_trip_along_a_windy_circle():
    trk = CircleTrack(0.0, 0.0, 150.0, 1, 22.0, 6.0, -2.0)
    for phi0, t in ((0.0, 3.0), (2.0, 17.5), (5.5, -8.0), (1.0, 200.0)):
        phi1 = trk.angle_after(phi0, t)
        sweep = (phi1 - phi0) % (2 * math.pi)
        assert trk.time_s(phi0, sweep) == pytest.approx(t % trk.lap_s, abs=1e-6)


# --- dwell placement: V = 20 m/s, W = 10 m/s, R = 100 m, r = 50 m (so beta = asin(r/R) = pi/6) ---
V, W, R, r = 20.0, 10.0, 100.0, 50.0
BETA = math.pi / 6
D = math.sqrt(R * R - r * r)
# Hand computation. Arc centred on the upwind heading, offset phi from its middle:
#   1/vg = (sqrt(V^2 - W^2 sin^2 phi) + W cos phi) / (V^2 - W^2)
# best  = R/(V^2-W^2) * (2 V E(pi/6, 1/2) + 2 W sin(pi/6)) ~ (1/3)(40 * 0.51788 + 10) = 10.238 s
# worst = best - 4 W R sin(beta)/(V^2 - W^2) = best - 6.667 s = 3.572 s   (arc flown downwind)
# lap = 39.132 s, so N = ceil(39.132/10.238) = 4 upwind, ceil(39.132/3.572) = 11 downwind,
# against 6 in still air (r/R = sin(pi/6) exactly).
E_INC = simpson(lambda p: math.sqrt(1 - 0.25 * math.sin(p) ** 2), 0.0, BETA)
BEST = R / (V * V - W * W) * (2 * V * E_INC + 2 * W * math.sin(BETA))
WORST = BEST - 4 * W * R * math.sin(BETA) / (V * V - W * W)
LAP = 39.13232558


def test_hand_computed_dwell_times():
    assert BEST == pytest.approx(10.238, abs=1e-3) and WORST == pytest.approx(3.572, abs=1e-3)
    for direction in (1, -1):
        we, wn = wind_vector_mps(W, 200.0)
        g = upwind_gamma(direction, 200.0)
        best = chord_timing(R, D, r, g, direction, V, we, wn)
        worst = chord_timing(R, D, r, g + math.pi, direction, V, we, wn)
        assert best.half_angle_rad == pytest.approx(BETA)
        assert best.dwell_s == pytest.approx(BEST, abs=1e-9)
        assert worst.dwell_s == pytest.approx(WORST, abs=1e-9)
        assert best.lap_s == pytest.approx(LAP, abs=1e-7)


@pytest.mark.parametrize("direction", [1, -1])
@pytest.mark.parametrize("from_deg", [0.0, 75.0, 260.0])
def test_upwind_placement_maximises_dwell(direction, from_deg):
    we, wn = wind_vector_mps(W, from_deg)
    g_best = upwind_gamma(direction, from_deg)
    scan = [chord_timing(R, D, r, 2 * math.pi * i / 360, direction, V, we, wn).dwell_s for i in range(360)]
    best = chord_timing(R, D, r, g_best, direction, V, we, wn).dwell_s
    assert best >= max(scan) - 1e-12
    i_best = max(range(360), key=scan.__getitem__)
    # the scan's best bearing is the analytic one (within the 1 degree grid)
    diff = (2 * math.pi * i_best / 360 - g_best) % (2 * math.pi)
    assert min(diff, 2 * math.pi - diff) <= math.radians(1.0) + 1e-9
    # the middle of the inside arc is flown straight into the wind
    mid = g_best + math.pi
    track = mid + direction * math.pi / 2
    into = math.radians(90 - from_deg)
    assert math.cos(track - into) == pytest.approx(1.0)


def _scenario(**over):
    data = {
        # the circle at sea level (120 m above ground 120 m below it): true airspeed = V, the
        # paper's numbers exactly (above sea level the plan flies V * EAS2TAS)
        "convoy": {"lat_deg": 47.0, "lon_deg": 8.0, "ground_alt_m": -120.0},
        "sensor": {"radius_m": r},
        "aircraft": {"count": 4, "airspeed_mps": V, "turn_radius_m": R, "altitude_m": 120.0},
        "wind": {"speed_mps": W, "from_deg": 200.0},
        "plan": {"direction": "cw", "min_separation_m": 10.0},
    }
    for k, v in over.items():
        sec, key = k.split("__")
        data.setdefault(sec, {})[key] = v
    return parse_scenario(data)


def test_plan_sizes_n_from_dwell_time_against_lap_time():
    plan = make_plan(_scenario())
    assert plan.n_required == 4 and plan.n_aircraft == 4
    assert plan.dwell_s == pytest.approx(BEST, abs=1e-9)
    assert plan.lap_s == pytest.approx(LAP, abs=1e-7)
    assert plan.handoff_slack_s == pytest.approx(BEST - LAP / 4, abs=1e-7)   # 0.455 s
    w = plan.wind
    assert (w.chosen_n, w.worst_n, w.still_air_n) == (4, 11, 6)
    assert w.worst_dwell_s == pytest.approx(WORST, abs=1e-9)
    assert w.still_air_dwell_s == pytest.approx(2 * R * BETA / V)
    # a wind-blind plan flies 6 aircraft; with the chord downwind they cover 6*3.572/39.13
    assert w.blind_worst_covered_fraction == pytest.approx(6 * WORST / LAP, abs=1e-9)
    assert any("wind-blind" in m for m in plan.warnings)
    # entries are spaced a lap/N apart in time, all at the same point of the shared circle
    offs = [a.entry_offset_s for a in plan.aircraft]
    assert offs == pytest.approx([i * plan.lap_s / 4 for i in range(4)], abs=1e-9)


def test_turn_radius_is_sized_for_worst_groundspeed_plus_margin():
    # V = 20, W = 10 at 30 deg bank: (20+10)^2 / (9.80665 tan 30) = 158.95 m, plus 12 m margin
    sc = parse_scenario({
        "convoy": {"lat_deg": 0.0, "lon_deg": 0.0},
        "sensor": {"radius_m": 100.0},
        "aircraft": {"count": 3, "airspeed_mps": 20.0, "max_bank_deg": 30.0, "altitude_m": 100.0,
                     "tracking_margin_m": 12.0},
        "wind": {"speed_mps": 10.0, "from_deg": 90.0},
    })
    plan = make_plan(sc)
    # at 100 m above sea level the 20 m/s are flown as 20 * EAS2TAS (1.0049) true airspeed
    k = math.sqrt((288.15 / (288.15 - 0.65)) ** 4.2558797)
    assert plan.turn_radius_m == pytest.approx((20 * k + 10) ** 2 / (9.80665 * math.tan(math.radians(30))) + 12.0)
    assert plan.turn_radius_m == pytest.approx(171.98, abs=0.01)
    # the still-air radius (V alone) would be 70.65 + 12 m: too tight for the downwind side
    assert plan.wind.still_air_turn_radius_m == pytest.approx((20 * k) ** 2 / (9.80665 * math.tan(math.radians(30))) + 12.0)


def simulate_inside_counts(plan, we, wn, dt=0.01, laps=2.0):
    """Integrate each aircraft's angle about its centre with RK4 (independent of the planner's
    quadrature) and count the aircraft inside the convoy disk at every step."""
    states = [a.phase_rad for a in plan.aircraft]
    R_, r_ = plan.turn_radius_m, plan.sensor_radius_m

    def dphi(phi, turn, V_):
        return turn * groundspeed_mps(phi + turn * math.pi / 2, V_, we, wn) / R_

    counts = []
    for _ in range(int(laps * plan.lap_s / dt)):
        c = 0
        for i, a in enumerate(plan.aircraft):
            turn = 1 if a.direction == "ccw" else -1
            p = states[i]
            c += math.hypot(a.center_e_m + R_ * math.cos(p), a.center_n_m + R_ * math.sin(p)) <= r_
            k1 = dphi(p, turn, a.airspeed_mps)
            k2 = dphi(p + dt / 2 * k1, turn, a.airspeed_mps)
            k3 = dphi(p + dt / 2 * k2, turn, a.airspeed_mps)
            k4 = dphi(p + dt * k3, turn, a.airspeed_mps)
            states[i] = p + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        counts.append(c)
    return counts


def _overlaps(counts, dt):
    runs, run = [], 0.0
    for c in counts:
        if c >= 2:
            run += dt
        elif run:
            runs.append(run)
            run = 0.0
    return runs


def test_simulated_coverage_in_wind_matches_the_plan():
    plan = make_plan(_scenario())
    counts = simulate_inside_counts(plan, *wind_vector_mps(W, 200.0))
    assert min(counts) >= 1                      # never a moment without an aircraft inside
    # each handoff overlaps by the slack (0.455 s), to the sampling step
    assert min(_overlaps(counts, 0.01)) == pytest.approx(plan.handoff_slack_s, abs=0.02)


def test_rotated_layout_in_wind_sizes_and_schedules_by_time():
    """Rotated circles meet the wind at different angles, so their dwells differ; the plan must
    still need more aircraft than the upwind shared circle and cover continuously."""
    shared = make_plan(_scenario())
    plan = make_plan(_scenario(plan__layout="rotated", aircraft__count=8, plan__layer_spacing_m=15.0))
    dwells = sorted(a.dwell_s for a in plan.aircraft)
    assert dwells[-1] - dwells[0] > 1.0
    assert plan.n_required > shared.n_required
    assert plan.covered_fraction == 1.0 and plan.handoff_slack_s >= 0
    counts = simulate_inside_counts(plan, *wind_vector_mps(W, 200.0), dt=0.02, laps=1.2)
    assert min(counts) >= 1
    assert min(_overlaps(counts, 0.02)) == pytest.approx(plan.handoff_slack_s, abs=0.04)
