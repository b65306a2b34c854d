"""control.correct and control.phase on synthetic tracks and on a recorded ArduPlane SITL flight."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from convoy_mav.control.circle import CircleWindow, measure_circle
from convoy_mav.control.correct import (NAV_LOITER_TIME, NAV_LOITER_TURNS, NAV_LOITER_UNLIM, RadiusRelation,
                                        Tolerance, corrected_item, decide, stored_radius_m)
from convoy_mav.control.phase import fleet_lap_s, flown_angle
from convoy_mav.control.schedule import Track, timing_from_plan
from convoy_mav.formats.tlog import read_tlog
from convoy_mav.geo import enu2geodetic, geodetic2enu
from convoy_mav.lab.events import read_events
from convoy_mav.missions.items import MissionItem, deg_to_e7

DATA = Path(__file__).resolve().parents[1] / "data" / "arduplane"
LAT0, LON0 = -35.3532, 149.1744


def _lap(radius_m, ce=0.0, cn=0.0, v=22.0, hz=5.0, t0=0.0, laps=1.0, direction=1, noise_m=0.0, seed=0):
    """A steady circle flown at v m/s: (t, e, n) samples."""
    w = v / radius_m
    t = t0 + np.arange(0.0, laps * 2 * math.pi / w, 1.0 / hz)
    a = direction * w * (t - t0)
    rng = np.random.default_rng(seed)
    return (t, ce + radius_m * np.cos(a) + noise_m * rng.standard_normal(t.size),
            cn + radius_m * np.sin(a) + noise_m * rng.standard_normal(t.size))


def _loiter(radius_m, command=NAV_LOITER_UNLIM, ccw=True):
    return MissionItem(seq=6, command=command, param3=-radius_m if ccw else radius_m,
                       x=deg_to_e7(LAT0), y=deg_to_e7(LON0), z=100.0)


def test_radius_stored_as_each_autopilot_stores_it():
    assert stored_radius_m(101.6, NAV_LOITER_UNLIM, "ardupilot") == 102.0
    assert stored_radius_m(254.6, NAV_LOITER_TURNS, "ardupilot") == 255.0
    assert stored_radius_m(263.4, NAV_LOITER_TURNS, "ardupilot") == 260.0     # 10 m steps above 255
    assert stored_radius_m(266.0, NAV_LOITER_TURNS, "ardupilot") == 270.0
    assert stored_radius_m(263.4, NAV_LOITER_UNLIM, "ardupilot") == 263.0     # 16-bit: whole metres
    assert stored_radius_m(101.637, NAV_LOITER_UNLIM, "px4") == 101.64


def _arduplane_flown(cmd_m):
    """ArduPlane at sea level in the fixtures: about 1.066 x commanded + 0.2 m (137.7 m for 129)."""
    return 1.066 * cmd_m + 0.2


@pytest.mark.parametrize("wrong", [1.2, 0.8])
def test_correction_loop_brings_a_20_percent_wrong_radius_to_plan_in_one_or_two_steps(wrong):
    planned = 128.45
    cmd = stored_radius_m(129 * wrong, NAV_LOITER_UNLIM, "ardupilot")
    item, rel, steps = _loiter(cmd), RadiusRelation(), []
    for _ in range(4):
        fit = measure_circle(*_lap(_arduplane_flown(abs(item.param3)), noise_m=0.3))
        c = decide(fit, planned_radius_m=planned, item=item, autopilot="ardupilot", relation=rel)
        if c is None:
            break
        steps.append((c.old_radius_m, c.new_radius_m))
        item = corrected_item(item, c, "ardupilot")
        assert item.param3 < 0 and item.param3 == -c.new_radius_m     # CCW kept, whole metres
    assert 1 <= len(steps) <= 2, steps
    assert abs(_arduplane_flown(abs(item.param3)) - planned) <= Tolerance().radius_m


def test_no_correction_within_tolerance_or_when_storage_cannot_do_better():
    rel = RadiusRelation()
    fit = measure_circle(*_lap(130.0))
    assert decide(fit, planned_radius_m=128.0, item=_loiter(129), autopilot="ardupilot", relation=rel) is None
    # 262 m flown for 258 planned on LOITER_TURNS (10 m steps above 255): 250 or 260 only
    fit = measure_circle(*_lap(262.0))
    c = decide(fit, planned_radius_m=258.0, item=_loiter(260, NAV_LOITER_TURNS), autopilot="ardupilot",
               relation=RadiusRelation())
    assert c is None
    # ArduPlane LOITER_TIME flies WP_LOITER_RAD: no radius in the item to rewrite
    fit = measure_circle(*_lap(160.0))
    assert decide(fit, planned_radius_m=128.0, item=_loiter(129, NAV_LOITER_TIME), autopilot="ardupilot",
                  relation=RadiusRelation()) is None


def test_floor_and_one_step_limit():
    fit = measure_circle(*_lap(300.0))
    c = decide(fit, planned_radius_m=100.0, item=_loiter(280), autopilot="ardupilot", relation=RadiusRelation(),
               min_radius_m=150.0)
    assert c.new_radius_m == 150.0                     # never below what the airframe can turn


def test_centre_offset_beyond_tolerance_moves_the_loiter_centre():
    fit = measure_circle(*_lap(128.5, ce=8.0, cn=-6.0))
    item = _loiter(129)
    c = decide(fit, planned_radius_m=128.45, item=item, autopilot="ardupilot", relation=RadiusRelation())
    assert c is not None and c.new_radius_m == c.old_radius_m == 129 and c.shifts_center
    new = corrected_item(item, c, "ardupilot")
    e, n, _ = geodetic2enu(new.lat_deg, new.lon_deg, 0.0, item.lat_deg, item.lon_deg, 0.0)
    assert e == pytest.approx(-8.0, abs=0.05) and n == pytest.approx(6.0, abs=0.05)
    # within 5 m: left alone
    assert decide(measure_circle(*_lap(128.5, ce=3.0, cn=-3.0)), planned_radius_m=128.45, item=item,
                  autopilot="ardupilot", relation=RadiusRelation()) is None


def test_a_track_still_spiralling_onto_a_new_radius_is_not_measured():
    t, e, n = _lap(150.0)
    r = np.linspace(160.0, 150.0, t.size)                 # converging from 160 to 150 m over the lap
    a = np.arctan2(n, e)
    fit = measure_circle(t, r * np.cos(a), r * np.sin(a))
    assert abs(fit.drift_m) > Tolerance().max_drift_m
    assert decide(fit, planned_radius_m=128.0, item=_loiter(140), autopilot="ardupilot",
                  relation=RadiusRelation()) is None


def test_window_drops_the_approach_and_recognises_a_circle_30_percent_wide():
    """The loiter item is current from far away (the approach leg); once on a circle 30 % wider
    than planned, the track is recognised as on its circle and the approach is dropped."""
    planned, flown = 100.0, 130.0
    w = CircleWindow(LAT0, LON0, settle_s=2.0, keep_s=60.0, refit_s=0.5)
    tol = Tolerance()
    t_app = np.arange(0.0, 20.0, 0.2)                     # straight north, from 440 m south of the circle
    got = None
    for t, n in zip(t_app, -570.0 + 22.0 * t_app):
        lat, lon, _ = enu2geodetic(0.0, n, 0.0, LAT0, LON0, 0.0)
        w.add(float(t), lat, lon, True)
    ts, _, _ = _lap(flown, t0=20.0, laps=1.2, direction=1)
    a0 = -math.pi / 2                                       # joins at the circle's south point
    for t in ts:
        ang = a0 + (t - 20.0) * 22.0 / flown
        lat, lon, _ = enu2geodetic(flown * math.cos(ang), flown * math.sin(ang), 0.0, LAT0, LON0, 0.0)
        w.add(float(t), lat, lon, True)
        fit = w.measure(float(t), tol.rms_limit_m, recent_s=8.0)
        if got is None and w.on_circle(fit, max_rms_m=tol.rms_limit_m(fit.radius_m) if fit else 0.0,
                                       min_arc_rad=math.pi / 4, off_tol_m=0.25 * (fit.radius_m if fit else 0.0)):
            got = (float(t), fit)
    assert got is not None and got[0] - 20.0 <= 12.0
    # recognised on the first stretch of the circle (its fit still a few metres out) ...
    assert got[1].radius_m == pytest.approx(flown, abs=5.0) and abs(got[1].radius_m - planned) > 25
    # ... and the approach is no longer in the window once the circle is flown
    last = w.measure(1e9, tol.rms_limit_m, recent_s=8.0)
    assert last.t_from_s >= 20.0 and last.radius_m == pytest.approx(flown, abs=0.05)
    assert last.steady(tol.rms_limit_m(flown), tol.min_arc_rad, tol.max_drift_m)


def test_phase_is_measured_about_the_flown_centre():
    fit = measure_circle(*_lap(150.0, ce=20.0, cn=0.0))
    assert flown_angle(20.0, 150.0, fit) == pytest.approx(math.pi / 2, abs=1e-3)
    assert flown_angle(20.0, 150.0, None) == pytest.approx(math.atan2(150, 20))


def test_fleet_lap_is_the_median_and_ignores_small_changes():
    assert fleet_lap_s([40.0, 40.4, 47.0], 36.0) == 40.4
    assert fleet_lap_s([36.1], 36.0) is None               # within 0.5 %
    assert fleet_lap_s([], 36.0) is None


def _start_plan(n=3, lap_s=36.0):
    aircraft = [{"name": f"uav{i + 1}", "autopilot": "ardupilot", "center_lat_deg": LAT0, "center_lon_deg": LON0,
                 "radius_m": 126.0, "direction": "ccw", "airspeed_mps": 22.0,
                 "phase_rad": (-2 * math.pi * i / n) % (2 * math.pi)} for i in range(n)]
    return {"lap_s": lap_s, "aircraft": aircraft, "missions": {"t_entry_s": 0.0}}


def test_retime_keeps_the_angular_spacing_and_spaces_entries_by_the_flown_lap():
    plan = _start_plan()
    ft = timing_from_plan(plan, {f"uav{i + 1}": i + 1 for i in range(3)})
    tracks = [Track(a, ft) for a in ft.aircraft]
    before = [tr.planned_angle(50.0) for tr in tracks]
    for tr in tracks:
        tr.retime(40.0, 50.0)
    assert [tr.planned_angle(50.0) for tr in tracks] == pytest.approx(before)       # continuous
    # spacing: uav2 reaches uav1's angle at t a lap/3 of the FLOWN lap later
    t1 = 200.0
    ang = tracks[0].planned_angle(t1)
    assert tracks[1].ahead_s(ang, t1) == pytest.approx(40.0 / 3, abs=1e-6)
    assert tracks[0].planned_angle(t1 + 40.0) == pytest.approx(ang, abs=1e-9)


def test_recorded_flight_phase_holds_still_only_at_the_measured_lap():
    """single-field0: ArduPlane SITL flew its circle 137.7 m for 128.4 m planned, so one lap took
    39.0 s where the timeline expects 37.0 s. Measured about the flown centre, the aircraft drifts
    2 s a lap behind the planned clock; re-timed to the lap measured over its first lap on the
    circle, it holds still over the next five laps."""
    f = DATA / "single-field0"
    plan = json.loads((f / "plan.json").read_text())
    rep = json.loads((f / "report.json").read_text())
    ac = plan["aircraft"][0]
    tr = read_tlog(f / "telemetry.tlog")[ac["sysid"]]
    cur = read_events(f / "telemetry.tlog")[ac["sysid"]].current
    ft = timing_from_plan(plan, {ac["name"]: ac["sysid"]})
    a = ft.aircraft[0]
    epoch, t0 = rep["time_base"]["tlog_epoch_s"], rep["time_base"]["t0_vehicle_s"][ac["name"]]
    t = tr.time_s - epoch - t0
    join = next(c[0] for c in cur if c[1] >= a.circle_seq) - epoch - t0
    e, n = tr.enu_m(a.center_lat_deg, a.center_lon_deg)
    first = (t >= join + 5.0) & (t <= join + 5.0 + a.lap_flown_s * 1.1)
    fit = measure_circle(t[first], e[first], n[first])
    later = np.nonzero(t >= fit.t_to_s)[0]
    later = later[t[later] <= fit.t_to_s + 5 * fit.lap_s]

    def drift(track):
        ahead = [track.ahead_s(flown_angle(e[i], n[i], fit), t[i]) for i in later]
        return float(np.polyfit(t[later], np.unwrap(np.array(ahead) / track.lap_s * 2 * np.pi), 1)[0]
                     * track.lap_s / (2 * np.pi) * fit.lap_s)      # s of phase per flown lap

    plain = Track(a, ft)
    assert drift(plain) == pytest.approx(a.lap_flown_s - fit.lap_s, abs=0.2)         # about -2 s a lap
    assert abs(a.lap_flown_s - fit.lap_s) > 1.5
    retimed = Track(a, ft)
    retimed.retime(fit.lap_s, float(fit.t_to_s))
    assert abs(drift(retimed)) < 0.05
