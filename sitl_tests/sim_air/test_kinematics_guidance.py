"""Kinematics and L1 guidance in isolation: physics identities and ArduPilot's own numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from convoy_mav.dryrun.track import fit_circle
from convoy_mav.sim import guidance as gd
from convoy_mav.sim.kinematics import (G_MPS2, AirframeLimits, DubinsState, Gusts, advance,
                                       eas2tas_isa)

COORDINATED = AirframeLimits(turn_efficiency=1.0)


def _hold_bank(bank_deg, v=20.0, seconds=60.0, wind=(0.0, 0.0), lim=COORDINATED):
    s = DubinsState(eas_mps=v, tas_mps=v, airborne=True)
    s.bank_rad = math.radians(bank_deg)
    pts = []
    for _ in range(int(seconds * 50)):
        advance(s, lim, 0.02, bank_cmd_rad=math.radians(bank_deg), climb_cmd_mps=0.0,
                eas_cmd_mps=v, eas2tas=1.0, wind_east_mps=wind[0], wind_north_mps=wind[1])
        pts.append((s.east_m, s.north_m))
    return s, np.array(pts)


@pytest.mark.parametrize("bank_deg, radius_m", [(45.0, 40.8), (30.0, 70.7)])
def test_coordinated_turn_radius(bank_deg, radius_m):
    # facts sheet sec. 3: R = V^2 / (g tan(phi)), V = 20 m/s
    _s, pts = _hold_bank(bank_deg)
    c = fit_circle(pts[:, 0], pts[:, 1])
    assert c.radius_m == pytest.approx(radius_m, abs=0.1)
    assert c.rms_residual_m < 0.01


def test_turn_efficiency_widens_the_circle():
    _s, pts = _hold_bank(30.0, lim=AirframeLimits(turn_efficiency=0.75))
    want = 20.0 ** 2 / (0.75 * G_MPS2 * math.tan(math.radians(30)))
    assert fit_circle(pts[:, 0], pts[:, 1]).radius_m == pytest.approx(want, abs=0.2)


def test_positive_bank_turns_clockwise():
    s, pts = _hold_bank(20.0, seconds=5.0)
    assert s.psi_rad < 0.0                                  # heading CCW from east decreased


def test_ground_velocity_is_air_velocity_plus_wind():
    s, pts = _hold_bank(0.0, seconds=10.0, wind=(3.0, -4.0))
    assert s.vel_east_mps == pytest.approx(23.0)
    assert s.vel_north_mps == pytest.approx(-4.0)
    assert pts[-1] == pytest.approx((230.0, -40.0), abs=1e-6)
    # in wind, a constant bank flies a trochoid that drifts downwind one wind-speed per second
    _s, pts = _hold_bank(30.0, seconds=2 * math.pi * 70.7 / 20.0, wind=(5.0, 0.0))
    assert pts[-1][0] - pts[0][0] == pytest.approx(5.0 * 2 * math.pi * 70.7 / 20.0, rel=0.02)


def test_airspeed_follows_tecs_pace_first_order_and_rate_capped():
    """Default limits: a speed-down is first order with speed_tau_s; a speed-up is also capped
    at speed_up_mps2 (SITL's DO_CHANGE_SPEED steps, sitl_tests/fidelity); unpaced, the acceleration limit alone."""
    lim = AirframeLimits()

    def after(eas0, target, seconds, paced=True, climb_mps=0.0):
        s = DubinsState(eas_mps=eas0, tas_mps=eas0, airborne=True)
        s.climb_mps = climb_mps
        for _ in range(int(round(seconds / 0.02))):
            advance(s, lim, 0.02, bank_cmd_rad=0.0, climb_cmd_mps=climb_mps, eas_cmd_mps=target, eas2tas=1.0,
                    wind_east_mps=0.0, wind_north_mps=0.0, tecs_paced=paced)
        return s.eas_mps

    down = after(22.0, 18.0, lim.speed_tau_s)
    assert down == pytest.approx(22.0 - 4.0 * (1 - math.exp(-1.0)), abs=0.05)     # 63 % in one tau
    # climbing, TECS sheds an excess far more slowly (SITL's climb after the take-off)
    assert lim.speed_tau_climb_s > 2 * lim.speed_tau_s
    climbing = after(22.0, 18.0, lim.speed_tau_climb_s, climb_mps=1.0)
    assert climbing == pytest.approx(22.0 - 4.0 * (1 - math.exp(-1.0)), abs=0.05)
    assert after(18.0, 26.0, 3.0) == pytest.approx(18.0 + 3.0 * lim.speed_up_mps2, abs=0.05)
    assert after(18.0, 26.0, 3.0, paced=False) == pytest.approx(18.0 + 3.0 * lim.accel_mps2, abs=0.05)


def test_bank_rate_and_climb_and_speed_limits():
    # speed_tau_s 0 and a high speed_up_mps2: the airframe's acceleration limit alone
    lim = AirframeLimits(max_roll_rate_dps=30.0, roll_tau_s=0.01, climb_max_mps=4.0,
                         vert_accel_mps2=100.0, accel_mps2=1.5, speed_tau_s=0.0, speed_tau_climb_s=0.0,
                         speed_up_mps2=10.0)
    s = DubinsState(eas_mps=20.0, tas_mps=20.0, airborne=True)
    for _ in range(25):                                     # 0.5 s
        advance(s, lim, 0.02, bank_cmd_rad=math.radians(60), climb_cmd_mps=20.0,
                eas_cmd_mps=30.0, eas2tas=1.1, wind_east_mps=0.0, wind_north_mps=0.0)
    assert math.degrees(s.bank_rad) == pytest.approx(15.0, abs=0.01)   # 30 deg/s for 0.5 s
    assert s.climb_mps == pytest.approx(4.0)
    assert s.eas_mps == pytest.approx(20.75)
    assert s.tas_mps == pytest.approx(20.75 * 1.1)
    for _ in range(200):
        advance(s, lim, 0.02, bank_cmd_rad=math.radians(80), climb_cmd_mps=0.0, eas_cmd_mps=30,
                eas2tas=1.0, wind_east_mps=0.0, wind_north_mps=0.0)
    assert math.degrees(s.bank_rad) == pytest.approx(lim.max_bank_deg)


def test_gusts_are_seeded_and_have_the_asked_spread():
    a, b, c = Gusts(2.0, seed=5), Gusts(2.0, seed=5), Gusts(2.0, seed=6)
    xa, xc = [], []
    for _ in range(20000):
        for g in (a, b, c):
            g.update(0.1)
        assert (a.east_mps, a.north_mps) == (b.east_mps, b.north_mps)
        xa.append(a.east_mps)
        xc.append(c.east_mps)
    assert xa != xc
    assert np.std(xa) == pytest.approx(2.0, rel=0.15)
    assert Gusts(0.0, seed=1).east_mps == 0.0


def test_eas2tas_matches_arduplane_table():
    # AP_Baro_atmosphere.cpp table (1976 standard atmosphere), linear between 0 and 1 kft:
    # density(100 m) = 1.22506 - (100 / 304.8) * (1.22506 - 1.18949) = 1.213390
    rho_table = 1.22506 - 100.0 / 304.8 * (1.22506 - 1.18949)
    assert eas2tas_isa(100.0) ** 2 == pytest.approx(1.225 / rho_table, rel=2e-4)
    rho_684 = 1.15496 - (684.09 - 609.6) / 304.8 * (1.15496 - 1.12095)    # 2..3 kft
    assert eas2tas_isa(684.09) ** 2 == pytest.approx(1.225 / rho_684, rel=5e-4)


def test_loiter_radius_scaling_rules():
    # NAVL1_LIM_BANK = 0: straight EAS2TAS^2 scaling
    assert gd.ardupilot_loiter_radius_m(150.0, baro_alt_amsl_m=100.0) == pytest.approx(
        150.0 * eas2tas_isa(100.0) ** 2)
    assert gd.ardupilot_loiter_radius_m(-150.0, baro_alt_amsl_m=0.0) == pytest.approx(150.0)
    k2 = eas2tas_isa(3000.0) ** 2
    assert k2 == pytest.approx(1.35, abs=0.01)              # facts sheet: "about 1.35" at 3000 m
    # LIM_BANK set: max(r, V^2 / (g tan(LIM_BANK)) * EAS2TAS^2)
    sea = 22.0 ** 2 / (G_MPS2 * math.tan(math.radians(30.0)))         # 85.5 m
    assert gd.ardupilot_loiter_radius_m(100.0, baro_alt_amsl_m=3000.0, loiter_bank_limit_deg=30,
                                        target_airspeed_mps=22.0) == pytest.approx(sea * k2)
    assert gd.ardupilot_loiter_radius_m(300.0, baro_alt_amsl_m=3000.0, loiter_bank_limit_deg=30,
                                        target_airspeed_mps=22.0) == pytest.approx(300.0)
    # sea-level radius beyond the requested one: back to straight scaling
    assert gd.ardupilot_loiter_radius_m(60.0, baro_alt_amsl_m=3000.0, loiter_bank_limit_deg=30,
                                        target_airspeed_mps=22.0) == pytest.approx(60.0 * k2)


@pytest.mark.parametrize("direction", [1, -1])
def test_circle_law_on_the_circle_is_pure_centripetal(direction):
    # on the circle, flying tangentially the right way: a = V^2 / R, turning into the circle
    r, v = 150.0, 23.0
    acc, on = gd.l1_loiter(0.0, r, direction * v, 0.0, 0.0, 0.0, r, direction, 15.0, 0.75)
    assert on
    assert acc == pytest.approx(direction * v * v / r)
    # 10 m outside: the PD term adds Kx * e
    acc, on = gd.l1_loiter(0.0, r + 10.0, direction * v, 0.0, 0.0, 0.0, r, direction, 15.0, 0.75)
    kx = (2 * math.pi / 15.0) ** 2
    assert acc == pytest.approx(direction * (kx * 10.0 + v * v / (r + 10.0)))


def test_capture_law_far_outside_points_at_the_centre():
    # 2 km east of the centre flying north: the capture law is in charge and turns left (west)
    acc, on = gd.l1_loiter(2000.0, 0.0, 0.0, 22.0, 0.0, 0.0, 150.0, 1, 17.0, 0.75)
    assert not on and acc < 0.0
    # flying straight at the centre: no lateral demand
    acc, on = gd.l1_loiter(2000.0, 0.0, -22.0, 0.0, 0.0, 0.0, 150.0, 1, 17.0, 0.75)
    assert not on and acc == pytest.approx(0.0, abs=1e-9)


def test_steady_offset_formula_matches_a_flown_circle():
    # closed form of guidance.steady_loiter_radius_m against integrating the same laws
    lim = AirframeLimits(turn_efficiency=0.75)
    s = DubinsState(north_m=-160.0, psi_rad=math.pi, eas_mps=23.5, tas_mps=23.5, airborne=True)
    rs = []
    for i in range(50 * 400):
        if i % 5 == 0:
            acc, _on = gd.l1_loiter(s.east_m, s.north_m, s.vel_east_mps, s.vel_north_mps,
                                    0.0, 0.0, 150.0, -1, 15.0, 0.75)
            bank = gd.roll_for_lateral_accel_rad(acc, math.radians(45))
        advance(s, lim, 0.02, bank_cmd_rad=bank, climb_cmd_mps=0.0, eas_cmd_mps=23.5,
                eas2tas=1.0, wind_east_mps=0.0, wind_north_mps=0.0)
        if i > 50 * 300:
            rs.append(math.hypot(s.east_m, s.north_m))
    want = gd.steady_loiter_radius_m(150.0, 23.5, period_s=15.0, turn_efficiency=0.75)
    assert want == pytest.approx(156.8, abs=0.2)
    assert np.mean(rs) == pytest.approx(want, abs=0.2)     # 10 Hz guidance, 0.5 s roll lag


def test_l1_waypoint_steers_onto_the_track():
    # track A(0,0) -> B(0,1000) northbound; aircraft 50 m west of it, heading north
    acc = gd.l1_waypoint(-50.0, 100.0, 0.0, 22.0, 0.0, 0.0, 0.0, 1000.0, 17.0, 0.75)
    assert acc > 0.0                                        # right turn, toward the track
    acc = gd.l1_waypoint(50.0, 100.0, 0.0, 22.0, 0.0, 0.0, 0.0, 1000.0, 17.0, 0.75)
    assert acc < 0.0
    assert gd.l1_waypoint(0.0, 100.0, 0.0, 22.0, 0.0, 0.0, 0.0, 1000.0, 17.0, 0.75) == \
        pytest.approx(0.0, abs=1e-9)
    # L1 distance: (1/pi) * damping * period * V_g
    assert gd.l1_distance_m(17.0, 0.75, 22.0) == pytest.approx(89.28, abs=0.01)
