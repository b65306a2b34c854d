"""The fake ArduPlane flies the reference loiters the way ArduPlane SITL flew them.

For each of the four logs in shared/data/arduplane: same home, same take-off heading, NAV_TAKEOFF
to 60 m, NAV_LOITER_UNLIM at 100 m around the same centre, 600 simulated seconds. The flown
telemetry goes through a real .tlog (TlogWriter -> pymavlink -> read_tlog) and is measured with
the same loiter_stats as the log. Tolerances: mean radius 0.5 m (0.3 %), min/max 1 m, roll 0.5 deg,
centre offset 0.5 m.

Why the radius is wider than commanded (no fudge table): ArduPlane's loiter_radius() scales the
radius by EAS2TAS^2 at the altitude its barometer believes (100 m here: the logs armed before the
GPS gave a field elevation, x1.0097), and L1's circle law settles outside that radius because
a bank of phi curves the SITL plane's path with only ~0.75 g tan(phi) (its logged roll vs V^2/r).
"""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from air_helpers import LOG_CASES, Mission, make
from convoy_mav.dryrun.track import loiter_stats
from convoy_mav.formats.tlog import TlogWriter, read_tlog
from convoy_mav.sim.aircraft import CMD_NAV_LOITER_UNLIM, CMD_NAV_TAKEOFF


def _fly_log_mission(track, p3: float, wind: float, tlog_path, arm_at_s: float = 0.0):
    home = (track.home_lat_deg, track.home_lon_deg, track.home_alt_amsl_m)
    moving = np.nonzero(track.groundspeed_mps > 5.0)[0][0]
    clat, clon = track.target_at(track.time_s[-1])
    a = make(home=home, wind_speed_mps=wind, wind_from_deg=270.0,
             start_heading_deg=float(track.heading_deg[moving]))
    m = Mission("ardupilot", home=home)
    m.add(CMD_NAV_TAKEOFF, alt=60.0)
    m.items.append(m.items[0].__class__(2, 6, CMD_NAV_LOITER_UNLIM, 0, 0, p3, 0,
                                        round(clat * 1e7), round(clon * 1e7), 100.0))
    a.set_mission(m.items)
    a.step(arm_at_s)
    assert a.arm(True) and a.start_mission()
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    t0_us = 1_800_000_000_000_000
    with TlogWriter(tlog_path) as w:
        for _ in range(6000):
            a.step(0.1)
            us = t0_us + round(a.time_s * 1e6)
            w.write(mavlink.MAVLink_global_position_int_message(
                round(a.time_s * 1000), round(a.lat_deg * 1e7), round(a.lon_deg * 1e7),
                round(a.alt_amsl_m * 1000), round(a.relative_alt_m * 1000),
                round(a.vel_north_mps * 100), round(a.vel_east_mps * 100), 0,
                round(a.heading_deg * 100) % 36000).pack(mav), us)
            w.write(mavlink.MAVLink_attitude_message(round(a.time_s * 1000),
                                                     np.radians(a.roll_deg), 0, 0, 0, 0, 0
                                                     ).pack(mav), us + 1)
    (sim,) = read_tlog(tlog_path).values()
    return a, sim, (clat, clon)


def _by_sector(track, centre, field: str) -> np.ndarray:
    late = track.since(track.time_s[-1] - 200.0)
    e, n = late.enu_m(*centre)
    sector = (np.degrees(np.arctan2(n, e)) % 360.0 // 30.0).astype(int)
    values = np.hypot(e, n) if field == "radius" else getattr(late, field)
    return np.array([values[sector == k].mean() for k in range(12)])


@pytest.mark.parametrize("stem", list(LOG_CASES))
def test_flown_loiter_matches_the_arduplane_log(log_tracks, stem, tmp_path):
    p3, wind = LOG_CASES[stem]
    log = log_tracks[stem]
    a, sim, centre = _fly_log_mission(log, p3, wind, tmp_path / f"{stem}.tlog")
    want = loiter_stats(log, *centre, log.time_s[-1] - 200.0)
    got = loiter_stats(sim, *centre, sim.time_s[-1] - 200.0)
    assert got.direction == want.direction == ("ccw" if p3 < 0 else "cw")
    assert got.mean_radius_m == pytest.approx(want.mean_radius_m, abs=0.5)
    assert got.min_radius_m == pytest.approx(want.min_radius_m, abs=1.0)
    assert got.max_radius_m == pytest.approx(want.max_radius_m, abs=1.0)
    assert got.center_offset_m == pytest.approx(want.center_offset_m, abs=0.5)
    # the mechanism, not only the outcome: the same bank angle, radius and ground speed at each
    # point of the circle (30-degree sectors about the centre; whole-window means would weigh
    # the sectors by how often a 200 s window happens to visit them)
    for field in ("roll_deg", "radius", "groundspeed_mps"):
        np.testing.assert_allclose(_by_sector(sim, centre, field), _by_sector(log, centre, field),
                                   atol={"roll_deg": 0.7, "radius": 1.0,
                                         "groundspeed_mps": 0.3}[field], err_msg=field)
    late_sim = sim.since(sim.time_s[-1] - 200.0)
    assert np.mean(late_sim.relative_alt_m) == pytest.approx(100.0, abs=0.5)
    # the closed-form steady state agrees with the flown one in calm air
    if wind == 0.0:
        assert a.expected_loiter_radius_m(p3, 100.0) == pytest.approx(got.mean_radius_m, abs=0.3)


@pytest.mark.parametrize("commanded, flown", [(150.0, 167.0), (200.0, 218.0), (182.0, 199.6)])
def test_arming_after_gps_origin_flies_wider(log_tracks, commanded, flown, tmp_path):
    """README: other flights of the same build flew 150 -> 167, 200 -> 218, 182 -> 199.6.

    Armed once the barometer knows the field elevation, EAS2TAS is taken at 684 m AMSL
    (x1.068 on the radius) instead of 100 m: the same law gives those wider circles.
    """
    log = log_tracks["cw200"]
    a, sim, centre = _fly_log_mission(log, commanded, 0.0, tmp_path / "late.tlog",
                                      arm_at_s=30.0)
    got = loiter_stats(sim, *centre, sim.time_s[-1] - 200.0)
    assert got.mean_radius_m == pytest.approx(flown, abs=1.0)
