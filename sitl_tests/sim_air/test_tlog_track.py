"""formats.tlog and dryrun.track against the real ArduPlane SITL logs and pymavlink's encoder."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from convoy_mav.dryrun.track import circle_stats, fit_circle, loiter_stats
from convoy_mav.errors import FormatError
from convoy_mav.formats.tlog import TlogWriter, read_tlog

# README of shared/data/arduplane: flown radius over the last 200 s, mean (min-max), direction
README = {
    "ccw150": (158.1, 157.5, 158.5, "ccw"),
    "cw200": (206.9, 206.2, 207.6, "cw"),
    "ccw300": (306.1, 305.3, 306.9, "ccw"),
    "ccw200-wind6": (207.0, 204.3, 209.8, "ccw"),
}
CENTER_LAT_E7, CENTER_LON_E7 = -353569669, 1491652374    # the loiter item the logs flew


@pytest.mark.parametrize("stem", list(README))
def test_reader_reproduces_readme_figures(log_tracks, stem):
    track = log_tracks[stem]
    mean, lo, hi, direction = README[stem]
    assert track.sysid == 1
    assert track.home_lat_deg == pytest.approx(-35.363262, abs=1e-6)
    assert track.home_alt_amsl_m == pytest.approx(584.0, abs=0.2)
    # the loiter centre the autopilot navigated to, from POSITION_TARGET_GLOBAL_INT
    clat, clon = track.target_at(track.time_s[-1])
    assert (round(clat * 1e7), round(clon * 1e7)) == (CENTER_LAT_E7, CENTER_LON_E7)
    st = loiter_stats(track, clat, clon, track.time_s[-1] - 200.0)
    # README figures are rounded to 0.1 m
    assert st.mean_radius_m == pytest.approx(mean, abs=0.1)
    assert st.min_radius_m == pytest.approx(lo, abs=0.1)
    assert st.max_radius_m == pytest.approx(hi, abs=0.1)
    assert st.direction == direction
    assert 2.0 < st.laps < 5.0
    assert st.samples == pytest.approx(2000, abs=5)        # 10 Hz for 200 s
    # 10 Hz positions, altitude held at 100 m, ~23.5 m/s true airspeed
    assert np.median(np.diff(track.time_s)) == pytest.approx(0.1, abs=0.005)
    late = track.since(track.time_s[-1] - 200.0)
    assert np.abs(late.relative_alt_m - 100.0).max() < 2.0
    if "wind" not in stem:
        assert np.nanmean(late.groundspeed_mps) == pytest.approx(23.5, abs=0.3)
    assert np.isfinite(late.roll_deg).all()


def test_calm_circle_centre_is_the_commanded_one(log_tracks):
    track = log_tracks["cw200"]
    st = loiter_stats(track, *track.target_at(track.time_s[-1]), track.time_s[-1] - 200.0)
    assert st.center_offset_m < 0.2
    assert st.fit_radius_m == pytest.approx(st.mean_radius_m, abs=0.05)


def test_wind_pushes_the_fitted_circle_downwind(log_tracks):
    # wind 6 m/s from 270: the least-squares circle sits off the commanded centre
    track = log_tracks["ccw200-wind6"]
    st = loiter_stats(track, *track.target_at(track.time_s[-1]), track.time_s[-1] - 200.0)
    assert 1.5 < st.center_offset_m < 4.0
    assert st.max_radius_m - st.min_radius_m > 4.0        # wobble about the commanded centre


def test_fit_circle_recovers_a_noisy_arc():
    rng = np.random.default_rng(7)
    ang = np.linspace(0.3, 2.0, 400)                      # a quarter-ish arc only
    e = 120.0 + 250.0 * np.cos(ang) + rng.normal(0, 0.5, ang.size)
    n = -40.0 + 250.0 * np.sin(ang) + rng.normal(0, 0.5, ang.size)
    c = fit_circle(e, n)
    assert c.center_east_m == pytest.approx(120.0, abs=0.5)
    assert c.center_north_m == pytest.approx(-40.0, abs=0.5)
    assert c.radius_m == pytest.approx(250.0, abs=0.5)
    assert c.rms_residual_m == pytest.approx(0.5, abs=0.1)


def test_circle_stats_direction():
    t = np.linspace(0, 4 * math.pi, 500)
    st = circle_stats(80 * np.cos(-t), 80 * np.sin(-t))
    assert st.direction == "cw" and st.laps == pytest.approx(2.0, abs=0.01)
    st = circle_stats(80 * np.cos(t), 80 * np.sin(t))
    assert st.direction == "ccw" and st.mean_radius_m == pytest.approx(80.0)


def test_fit_circle_rejects_collinear_points():
    with pytest.raises(ValueError, match="collinear"):
        fit_circle(np.arange(10.0), 2 * np.arange(10.0))
    with pytest.raises(ValueError, match=">= 3"):
        fit_circle(np.array([0.0, 1.0]), np.array([0.0, 1.0]))


def _gpi(mav, t_ms, lat_e7, lon_e7, rel_mm, hdg_cd, vx, vy):
    return mavlink.MAVLink_global_position_int_message(t_ms, lat_e7, lon_e7, 584000 + rel_mm,
                                                       rel_mm, vx, vy, 0, hdg_cd).pack(mav)


def test_writer_round_trip_through_pymavlink(tmp_path):
    path = tmp_path / "out.tlog"
    path.write_bytes(b"old log")                           # replaced only on close
    macs = {s: mavlink.MAVLink(None, srcSystem=s, srcComponent=1) for s in (3, 7)}
    t0_us = 1_797_120_000_000_000
    with TlogWriter(path) as w:
        for i in range(50):
            for s, mav in macs.items():
                w.write(_gpi(mav, i * 100, -353632621 + 10 * i * s, 1491652374 - i, 100000 + i,
                             9000, 300, 400), t0_us + i * 100_000)
                att = mavlink.MAVLink_attitude_message(i * 100, math.radians(10 * s), 0, 0, 0, 0,
                                                       0).pack(mav)
                w.write(att, t0_us + i * 100_000 + 50)
        assert path.read_bytes() == b"old log"
        assert w.records == 200
    tracks = read_tlog(path)
    assert sorted(tracks) == [3, 7]
    for s, tr in tracks.items():
        assert len(tr) == 50
        assert tr.time_s[0] == pytest.approx(t0_us / 1e6)
        assert tr.time_s[-1] - tr.time_s[0] == pytest.approx(4.9)
        assert tr.lat_deg[10] == pytest.approx((-353632621 + 100 * s) * 1e-7, abs=1e-9)
        assert tr.relative_alt_m[-1] == pytest.approx(100.049)
        assert tr.groundspeed_mps[0] == pytest.approx(5.0)
        assert tr.heading_deg[0] == pytest.approx(90.0)
        assert tr.roll_deg[5] == pytest.approx(10.0 * s, abs=1e-4)
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".tmp")]


def test_reader_errors_are_one_line(tmp_path):
    with pytest.raises(FormatError, match="no such file"):
        read_tlog(tmp_path / "missing.tlog")
    junk = tmp_path / "junk.tlog"
    junk.write_bytes(os.urandom(3000))
    with pytest.raises(FormatError) as exc:
        read_tlog(junk)
    assert "\n" not in str(exc.value) and "junk.tlog" in str(exc.value)
