"""The wind-aware dwell timing against a real ArduPlane SITL loiter in wind (data/arduplane).

arduplane-loiter-ccw200-wind6.tlog: NAV_LOITER_UNLIM, 200 m commanded CCW, 6 m/s wind from 270.
The planner assumes the autopilot holds a ground circle at constant airspeed, so that the
groundspeed round the circle is W.t + sqrt(V^2 - (W x t)^2). Here the real track decides:
  1. that groundspeed law fits the logged groundspeed with one free parameter (true airspeed V);
  2. with that V, the planner's chord_timing predicts the time the real aircraft spent inside a
     convoy disk placed upwind, downwind and crosswind of the real circle, and the lap time;
  3. the upwind placement the planner chooses is the one with the longest real dwell.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from convoy_mav.planner import CircleTrack, chord_timing, groundspeed_mps, upwind_gamma, wind_vector_mps

from .real_logs import settled_track

LOG = "arduplane-loiter-ccw200-wind6.tlog"
WIND_MPS, WIND_FROM_DEG = 6.0, 270.0


@pytest.fixture(scope="module")
def track():
    tr = settled_track(LOG, 300.0)          # the last 300 s: settled on the circle
    t, e, n, gs = tr["time_s"], tr["east_m"], tr["north_m"], tr["groundspeed_mps"]
    # least-squares circle centre (Kasa fit)
    A = np.column_stack([2 * e, 2 * n, np.ones_like(e)])
    (a, b, _c), *_ = np.linalg.lstsq(A, e * e + n * n, rcond=None)
    e, n = e - a, n - b
    phi = np.arctan2(n, e)
    adv = np.unwrap(phi) - phi[0]
    turn = int(np.sign(adv[-1]))
    # whole laps only, so no part of the circle is over-represented
    laps = int(abs(adv[-1]) // (2 * math.pi))
    j = int(np.searchsorted(turn * adv, laps * 2 * math.pi))
    return dict(t=t[:j], e=e[:j], n=n[:j], gs=gs[:j], phi=phi[:j], turn=turn, laps=laps,
                radius=float(np.hypot(e, n).mean()), dt=float(np.median(np.diff(t))))


@pytest.fixture(scope="module")
def airspeed(track):
    """True airspeed (m/s) that best fits the logged groundspeed to the planner's law."""
    we, wn = wind_vector_mps(WIND_MPS, WIND_FROM_DEG)
    th = track["phi"] + track["turn"] * math.pi / 2
    grid = np.arange(18.0, 28.0, 0.01)
    rms = [np.sqrt(np.mean((groundspeed_mps(th, v, we, wn) - track["gs"]) ** 2)) for v in grid]
    i = int(np.argmin(rms))
    return float(grid[i]), float(rms[i])


def test_groundspeed_law_fits_the_real_aircraft(track, airspeed):
    v, rms = airspeed
    assert track["turn"] == 1                       # CCW, as commanded (param3 < 0)
    assert track["radius"] == pytest.approx(207.0, abs=1.0)   # README: 207.0 flown for 200
    assert 22.0 <= v <= 25.0                        # TAS; VFR_HUD shows 22 m/s (EAS)
    assert rms < 0.15                               # m/s, over a 6 m/s wind's 12 m/s swing
    assert track["gs"].max() - track["gs"].min() == pytest.approx(2 * WIND_MPS, abs=0.5)


def test_lap_time_matches(track, airspeed):
    v, _ = airspeed
    we, wn = wind_vector_mps(WIND_MPS, WIND_FROM_DEG)
    lap_real = (track["t"][-1] - track["t"][0] + track["dt"]) / track["laps"]
    lap_model = CircleTrack(0.0, 0.0, track["radius"], track["turn"], v, we, wn).lap_s
    assert lap_real == pytest.approx(lap_model, rel=0.005)


@pytest.mark.parametrize("r", [100.0, 150.0])
def test_dwell_times_by_chord_placement_match(track, airspeed, r):
    v, _ = airspeed
    we, wn = wind_vector_mps(WIND_MPS, WIND_FROM_DEG)
    R = track["radius"]
    d = math.sqrt(R * R - r * r)
    g_up = upwind_gamma(track["turn"], WIND_FROM_DEG)
    real, model = {}, {}
    for name, g in (("up", g_up), ("cross", g_up + math.pi / 2), ("down", g_up + math.pi)):
        # gamma is the bearing of the circle centre seen from the convoy: convoy = -d u(gamma)
        cx, cy = -d * math.cos(g), -d * math.sin(g)
        inside = np.hypot(track["e"] - cx, track["n"] - cy) <= r
        real[name] = inside.sum() * track["dt"] / track["laps"]
        model[name] = chord_timing(R, d, r, g, track["turn"], v, we, wn).dwell_s
        assert real[name] == pytest.approx(model[name], abs=0.2), name   # two 10 Hz samples
    assert real["up"] > real["cross"] > real["down"]
    assert real["up"] / real["down"] == pytest.approx(model["up"] / model["down"], rel=0.04)
