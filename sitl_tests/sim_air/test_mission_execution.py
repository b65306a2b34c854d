"""Mission execution per personality: the autopilot habits of facts sheet sections 1-3."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from air_helpers import Mission, fly, make, radii, swept_turns
from convoy_mav.dryrun.track import circle_stats
from convoy_mav.sim.aircraft import (CMD_DO_CHANGE_SPEED, CMD_DO_JUMP, CMD_NAV_DELAY,
                                     CMD_NAV_LOITER_TIME, CMD_NAV_LOITER_TO_ALT,
                                     CMD_NAV_LOITER_TURNS, CMD_NAV_LOITER_UNLIM,
                                     CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT)

BOTH = ["ardupilot", "px4"]


def _airborne(personality="ardupilot", **kw):
    return make(personality, start_airborne=True, start_alt_m=100.0, **kw)


def _of(events, kind):
    return [(t, e) for t, e in events if e.kind == kind]


def _start(a, m):
    a.set_mission(m.items)
    assert a.arm(True)
    assert a.start_mission()


@pytest.mark.parametrize("personality, first", [("ardupilot", 1), ("px4", 0)])
def test_execution_starts_after_the_home_slot(personality, first):
    a = make(personality, start_heading_deg=90.0)
    m = Mission(personality)
    to = m.add(CMD_NAV_TAKEOFF, alt=60.0)
    assert to == first
    wp = m.add(CMD_NAV_WAYPOINT, at=(1500.0, 0.0), alt=80.0)
    _start(a, m)
    events, s = fly(a, 200.0)
    cur = [e.seq for _t, e in _of(events, "current")]
    assert cur[:2] == [first, wp]
    reached = [e.seq for _t, e in _of(events, "reached")]
    assert reached[:2] == [first, wp]
    t_to = _of(events, "reached")[0][0]
    # the take-off climbs to p7 on the current heading (east), then the next item starts
    k = s[:, 0] <= t_to
    assert 60.0 <= s[k, 3].max() < 62.0                  # SITL: "Takeoff complete at 60.69m"
    assert np.abs(s[k, 2]).max() < 1.0 and s[k, 1][-1] > 100.0
    if personality == "ardupilot":
        texts = [e.text for _t, e in _of(events, "text")]
        assert f"Mission: {first} Takeoff" in texts and f"Mission: {wp} WP" in texts


@pytest.mark.parametrize("personality", BOTH)
def test_loiter_time_radius_per_personality(personality):
    # ArduPlane: "no room for radius", WP_LOITER_RAD is used and only p3 < 0 means CCW;
    # PX4: p3 is the radius, its sign the direction
    for p3 in (250.0, -250.0):
        a = _airborne(personality)
        m = Mission(personality)
        m.add(CMD_NAV_LOITER_TIME, p1=10000.0, p3=p3, at=(0.0, 600.0))
        _start(a, m)
        _ev, s = fly(a, 400.0)
        st = circle_stats(s[s[:, 0] > 250, 1], s[s[:, 0] > 250, 2] - 600.0)
        assert st.direction == ("ccw" if p3 < 0 else "cw")
        want = a.expected_loiter_radius_m(60.0 if personality == "ardupilot" else 250.0)
        assert st.mean_radius_m == pytest.approx(want, rel=0.01)


def test_ardupilot_leaves_a_loiter_only_heading_for_the_next_waypoint():
    a = _airborne()
    m = Mission("ardupilot")
    lt = m.add(CMD_NAV_LOITER_TURNS, p1=2, p3=150.0, at=(0.0, 600.0))
    nxt = m.add(CMD_NAV_WAYPOINT, at=(3000.0, 2000.0))
    _start(a, m)
    events, s = fly(a, 600.0)
    t_exit = [t for t, e in _of(events, "reached") if e.seq == lt][0]
    row = s[np.searchsorted(s[:, 0], t_exit)]
    bearing = math.degrees(math.atan2(3000.0 - row[1], 2000.0 - row[2])) % 360.0
    assert abs((row[4] - bearing + 180.0) % 360.0 - 180.0) <= 10.0
    on = s[(s[:, 0] <= t_exit)]
    circling = on[np.abs(np.hypot(on[:, 1], on[:, 2] - 600.0) - 157.0) < 5.0]
    turns = abs(swept_turns(circling, (0.0, 600.0), circling[0, 0]))
    assert 2.0 <= turns < 3.05            # 2 turns, then up to one more lap to line up
    assert [e.seq for _t, e in _of(events, "current")][-1] == nxt


def test_ardupilot_loiter_time_is_quantised_by_the_exit_heading():
    holds = []
    for exit_north in (2000.0, -2000.0):
        a = _airborne()
        m = Mission("ardupilot")
        lt = m.add(CMD_NAV_LOITER_TIME, p1=60.0, at=(0.0, 600.0))
        m.add(CMD_NAV_WAYPOINT, at=(0.0, exit_north))
        _start(a, m)
        events, s = fly(a, 500.0)
        t_exit = [t for t, e in _of(events, "reached") if e.seq == lt][0]
        holds.append(t_exit)
    lap_s = 2 * math.pi * 75.0 / 23.5
    assert abs(holds[0] - holds[1]) > 0.2 * lap_s       # same 60 s, different exit times


def test_px4_loiter_time_exits_on_time_without_force_heading():
    a = _airborne("px4")
    m = Mission("px4")
    lt = m.add(CMD_NAV_LOITER_TIME, p1=60.0, p2=0.0, p3=150.0, at=(0.0, 600.0))
    m.add(CMD_NAV_WAYPOINT, at=(0.0, 3000.0))
    _start(a, m)
    events, s = fly(a, 400.0)
    t_exit = [t for t, e in _of(events, "reached") if e.seq == lt][0]
    d = np.hypot(s[:, 1], s[:, 2] - 600.0)
    t_on = s[np.nonzero(np.abs(d - 150.0) < 8.0)[0][0], 0]
    assert t_exit - t_on == pytest.approx(60.0, abs=8.0)


@pytest.mark.parametrize("personality, waits", [("ardupilot", False), ("px4", True)])
def test_nav_delay(personality, waits):
    a = _airborne(personality)
    m = Mission(personality)
    d = m.add(CMD_NAV_DELAY, p1=30.0, frame=2)
    _start(a, m)
    events, _s = fly(a, 40.0)
    t = [t for t, e in _of(events, "reached") if e.seq == d][0]
    if waits:
        assert t == pytest.approx(30.0, abs=0.2)
    else:
        assert t < 0.2                     # ArduPlane: "don't delay while armed"


@pytest.mark.parametrize("personality, slowed_before_wp", [("ardupilot", True), ("px4", False)])
def test_do_change_speed_timing(personality, slowed_before_wp):
    # ArduPlane runs the DO items after a NAV item as soon as that NAV item starts; PX4 in order
    a = _airborne(personality, start_heading_deg=0.0)
    m = Mission(personality)
    wp1 = m.add(CMD_NAV_WAYPOINT, at=(0.0, 1500.0))
    m.add(CMD_DO_CHANGE_SPEED, p1=0, p2=16.0, p3=-1, frame=2)
    m.add(CMD_NAV_WAYPOINT, at=(0.0, 4000.0))
    _start(a, m)
    events, s = fly(a, 150.0)
    t1 = [t for t, e in _of(events, "reached") if e.seq == wp1][0]
    before = s[np.searchsorted(s[:, 0], t1) - 5, 6]
    assert before == pytest.approx(16.0 if slowed_before_wp else 22.0, abs=0.1)
    assert s[-1, 6] == pytest.approx(16.0, abs=0.1)


def test_change_speed_semantics():
    ap = _airborne("ardupilot")
    assert not ap.change_speed(0, 5.0)                  # outside AIRSPEED_MIN..MAX
    assert ap.change_speed(1, 18.0)                     # ground speed: sets MIN_GROUNDSPD
    assert ap.params["MIN_GROUNDSPD"] == 18.0
    fly(ap, 20.0)
    assert ap.airspeed_mps == pytest.approx(22.0, abs=0.1)   # calm air: already above 18 m/s
    px = _airborne("px4")
    assert px.change_speed(1, 18.0)                     # PX4 does not tell air from ground
    fly(px, 20.0)
    assert px.airspeed_mps == pytest.approx(18.0, abs=0.05)
    assert px.change_speed(0, -2.0)                     # -2: back to the default
    fly(px, 20.0)
    assert px.airspeed_mps == pytest.approx(22.0, abs=0.05)


def test_min_groundspeed_raises_airspeed_into_a_headwind():
    a = _airborne("ardupilot", wind_speed_mps=14.0, wind_from_deg=0.0)
    a.reposition(0.0, 0.0, 100.0)                       # hold first, then head north, upwind
    lat, lon = a.lat_deg, a.lon_deg
    assert a.change_speed(1, 15.0)
    from air_helpers import e7
    x, y = e7(0.0, 20000.0)
    assert a.reposition(x / 1e7, y / 1e7, 100.0)
    _ev, s = fly(a, 120.0)
    assert a.airspeed_mps > 25.0
    assert a.groundspeed_mps == pytest.approx(15.0, abs=0.3)
    assert (lat, lon) != (a.lat_deg, a.lon_deg)


@pytest.mark.parametrize("personality", BOTH)
def test_mission_end(personality):
    a = _airborne(personality)
    m = Mission(personality)
    m.add(CMD_NAV_WAYPOINT, at=(1500.0, 0.0))
    _start(a, m)
    events, s = fly(a, 400.0)
    if personality == "ardupilot":                      # "Mission complete, changing mode to RTL"
        assert [e.text for _t, e in _of(events, "mode")] == ["RTL"]
        assert a.mode == "RTL" and a.loiter_center_enu_m == (0.0, 0.0)
        assert np.hypot(s[-100:, 1], s[-100:, 2]).max() < 100.0
    else:                                                # PX4 loiters where the mission ended
        assert a.mode == "AUTO" and not _of(events, "mode")
        c = a.loiter_center_enu_m
        assert math.hypot(c[0] - 1500.0, c[1]) < 150.0


def test_do_jump_repeats():
    a = _airborne()
    m = Mission("ardupilot")
    wa = m.add(CMD_NAV_WAYPOINT, at=(1000.0, 0.0))
    wb = m.add(CMD_NAV_WAYPOINT, at=(1000.0, 1000.0))
    m.add(CMD_DO_JUMP, p1=wa, p2=2, frame=2)
    wc = m.add(CMD_NAV_WAYPOINT, at=(0.0, 1000.0))
    _start(a, m)
    events, _s = fly(a, 900.0)
    reached = [e.seq for _t, e in _of(events, "reached")]
    assert reached[:7] == [wa, wb, wa, wb, wa, wb, wc]


@pytest.mark.parametrize("personality", BOTH)
def test_reposition_guided_loiter(personality):
    a = _airborne(personality)
    from air_helpers import e7
    x, y = e7(500.0, 800.0)
    assert a.reposition(x / 1e7, y / 1e7, 120.0, radius_m=300.0, ccw=True)
    assert a.mode == "GUIDED"
    _ev, s = fly(a, 500.0)
    st = circle_stats(s[s[:, 0] > 300, 1] - 500.0, s[s[:, 0] > 300, 2] - 800.0)
    assert st.direction == "ccw"
    assert st.mean_radius_m == pytest.approx(a.expected_loiter_radius_m(300.0, 120.0), rel=0.01)
    assert a.relative_alt_m == pytest.approx(120.0, abs=0.5)


def test_modes_loiter_here_and_rtl_home():
    a = _airborne(start_heading_deg=90.0)
    fly(a, 1.0)
    a.set_mode("MANUAL")
    fly(a, 60.0)
    here = (a.east_m, a.north_m)
    assert here[0] > 1000.0                              # wings level, straight east
    assert a.set_mode("LOITER")
    assert a.loiter_center_enu_m == pytest.approx(here)
    fly(a, 100.0)
    assert a.set_mode("RTL")
    _ev, s = fly(a, 300.0)
    assert a.loiter_center_enu_m == (0.0, 0.0)
    r = radii(s, (0.0, 0.0), s[0, 0] + 200.0)
    assert r.mean() == pytest.approx(a.expected_loiter_radius_m(60.0), rel=0.02)
    assert a.relative_alt_m == pytest.approx(a.params["RTL_ALTITUDE"], abs=1.0)
    assert not a.set_mode("ACRO")


@pytest.mark.parametrize("personality", BOTH)
@pytest.mark.parametrize("p3", [-200.0, 200.0])
def test_loiter_in_10_mps_wind(personality, p3):
    # issue 4: radius within 3 % and the commanded direction, in 10 m/s wind
    a = _airborne(personality, wind_speed_mps=10.0, wind_from_deg=225.0, gust_mps=0.5, seed=4)
    m = Mission(personality)
    m.add(CMD_NAV_LOITER_UNLIM, p3=p3, at=(0.0, 700.0))
    _start(a, m)
    _ev, s = fly(a, 600.0)
    late = s[s[:, 0] > 300.0]
    st = circle_stats(late[:, 1], late[:, 2] - 700.0)
    assert st.direction == ("ccw" if p3 < 0 else "cw")
    assert st.mean_radius_m == pytest.approx(a.expected_loiter_radius_m(p3), rel=0.03)
    assert st.center_offset_m < 10.0


def test_ardupilot_radius_below_the_roll_limit_flies_a_larger_circle():
    # not rejected: L1 asks for more, the roll limit clips it, the circle grows
    a = _airborne()
    m = Mission("ardupilot")
    m.add(CMD_NAV_LOITER_UNLIM, p3=-30.0, at=(0.0, 400.0))
    _start(a, m)
    _ev, s = fly(a, 300.0)
    late = s[s[:, 0] > 200.0]
    r = np.hypot(late[:, 1], late[:, 2] - 400.0)
    v = a.true_airspeed_mps
    assert np.abs(late[:, 5]).max() == pytest.approx(45.0, abs=0.5)
    assert r.mean() == pytest.approx(v * v / (0.748 * 9.80665), rel=0.05)
    assert r.mean() == pytest.approx(a.expected_loiter_radius_m(-30.0), rel=0.05)


def test_loiter_to_alt_climbs_then_leaves():
    a = _airborne()
    m = Mission("ardupilot")
    la = m.add(CMD_NAV_LOITER_TO_ALT, p2=-180.0, at=(0.0, 600.0), alt=160.0)
    # next waypoint due north: the circle's tangent points at it only a quarter lap past the
    # south point (ArduPlane judges the heading at the aircraft's projection on the circle, so a
    # waypoint dead ahead would be left for as soon as the altitude is reached)
    m.add(CMD_NAV_WAYPOINT, at=(0.0, 3000.0), alt=160.0)
    _start(a, m)
    events, s = fly(a, 300.0)
    t_exit = [t for t, e in _of(events, "reached") if e.seq == la][0]
    row = s[np.searchsorted(s[:, 0], t_exit)]
    assert row[3] == pytest.approx(160.0, abs=5.0)
    k = (s[:, 0] > 10.0) & (s[:, 0] < t_exit)
    assert swept_turns(s[k], (0.0, 600.0), 10.0) > 0.1       # counter-clockwise (p2 < 0)


def test_partial_reupload_keeps_flying_the_current_loiter():
    # ArduPilot writes items as they arrive: the loiter being flown is unchanged, so it carries on
    a = _airborne()
    m = Mission("ardupilot")
    lt = m.add(CMD_NAV_LOITER_TURNS, p1=3, p3=150.0, at=(0.0, 600.0))
    m.add(CMD_NAV_WAYPOINT, at=(2000.0, 0.0))
    _start(a, m)
    fly(a, 150.0)
    turns_before = a._nav.sum_deg
    m.items[2] = m.items[2].__class__(2, 6, CMD_NAV_WAYPOINT, 0, 0, 0, 0, m.items[2].x + 1000,
                                      m.items[2].y, 100.0)
    a.set_mission(m.items)
    assert a.current_seq == lt and a._nav.sum_deg == turns_before


def test_commands_refused_as_real_autopilots_do():
    a = make("ardupilot")
    assert not a.set_mode("AUTO")                        # nothing to fly
    assert not a.start_mission()
    m = Mission("ardupilot")
    m.add(CMD_NAV_TAKEOFF, alt=50.0)
    a.set_mission(m.items)
    assert not a.set_current(5)
    assert a.set_current(0) and a.current_seq == 1      # ArduPilot never executes its home slot
    assert not a.reposition(0.0, 0.0, 100.0)            # on the ground
    b = _airborne()
    assert not b.arm(False) and b.armed                 # no disarm in flight
    with pytest.raises(ValueError, match="personality"):
        make("inav")


def test_step_accumulates_fractional_time_and_is_deterministic():
    a = _airborne(gust_mps=1.5, seed=11, wind_speed_mps=5.0)
    for _ in range(3):
        a.step(1.0 / 30.0)
    assert a.time_s == pytest.approx(0.1, abs=1e-12)
    b = _airborne(gust_mps=1.5, seed=11, wind_speed_mps=5.0)
    c = _airborne(gust_mps=1.5, seed=12, wind_speed_mps=5.0)
    b.step(0.1)
    c.step(0.1)
    for x in (a, b, c):
        x.set_mode("LOITER")
    _e, sa = fly(a, 200.0, dt=0.5)
    _e, sb = fly(b, 200.0, dt=0.25)                     # step size does not change the flight
    _e, sc = fly(c, 200.0, dt=0.5)
    sb = sb[1::2]
    assert np.array_equal(sa[:, 1:], sb[:, 1:])
    assert not np.allclose(sa[-1, 1:3], sc[-1, 1:3])


def test_geodetic_edge_agrees_with_convoy_mav_geo():
    from convoy_mav import geo
    a = _airborne(start_heading_deg=45.0)
    fly(a, 300.0)
    lat, lon, _alt = geo.enu2geodetic(a.east_m, a.north_m, 0.0, a.home_lat_deg, a.home_lon_deg,
                                      a.home_alt_amsl_m)
    assert a.lat_deg == pytest.approx(lat, abs=1e-8) and a.lon_deg == pytest.approx(lon, abs=1e-8)
    assert a.alt_amsl_m == pytest.approx(a.home_alt_amsl_m + a.relative_alt_m)


def test_coordinated_airframe_flies_exactly_loiter_radius():
    # with a perfectly coordinated airframe the circle law has no steady offset: the flown radius
    # is ArduPlane's loiter_radius() = r * EAS2TAS^2 (at 100 m: x1.0097)
    from convoy_mav.sim.kinematics import eas2tas_isa
    a = _airborne(params={"SIM_TURN_EFF": 1.0})
    m = Mission("ardupilot")
    m.add(CMD_NAV_LOITER_UNLIM, p3=150.0, at=(0.0, 500.0))
    _start(a, m)
    _ev, s = fly(a, 400.0)
    r = radii(s, (0.0, 500.0), 250.0)
    assert r.mean() == pytest.approx(150.0 * eas2tas_isa(100.0) ** 2, abs=0.1)
    a.params["SIM_TURN_EFF"] = 0.748                     # PARAM_SET takes effect in flight
    _ev, s = fly(a, 300.0)
    assert radii(s, (0.0, 500.0), s[0, 0] + 150.0).mean() == pytest.approx(
        a.expected_loiter_radius_m(150.0), abs=0.3)


@pytest.mark.parametrize("personality", BOTH)
def test_land_touches_down_and_disarms(personality):
    from convoy_mav.sim.aircraft import CMD_NAV_LAND
    a = _airborne(personality, start_heading_deg=90.0)
    m = Mission(personality)
    ld = m.add(CMD_NAV_LAND, at=(3000.0, 0.0), alt=0.0)
    _start(a, m)
    events, s = fly(a, 200.0)
    kinds = [(e.kind, e.seq) for _t, e in events if e.kind in ("landed", "reached", "disarmed")]
    assert kinds == [("landed", ld), ("reached", ld), ("disarmed", -1)]
    assert not a.armed and not a.airborne and a.relative_alt_m == 0.0
    fly(a, 10.0)
    assert a.groundspeed_mps == 0.0


def test_reselecting_the_mode_keeps_the_loiter_going():
    a = _airborne()
    m = Mission("ardupilot")
    m.add(CMD_NAV_LOITER_TURNS, p1=5, p3=150.0, at=(0.0, 600.0))
    _start(a, m)
    fly(a, 120.0)
    laps = a._nav.sum_deg
    assert laps > 0.0
    assert a.set_mode("AUTO") and a._nav.sum_deg == laps
    a.set_mode("LOITER")
    centre = a.loiter_center_enu_m
    fly(a, 10.0)
    assert a.set_mode("LOITER") and a.loiter_center_enu_m == centre


def test_ardupilot_waypoint_acceptance_shrinks_for_straight_legs():
    # turn_distance(): min(WP_RADIUS * EAS2TAS^2, L1), scaled by turn angle / 90 below 90 deg
    a = _airborne(start_heading_deg=0.0)
    m = Mission("ardupilot")
    straight = m.add(CMD_NAV_WAYPOINT, at=(0.0, 1500.0))
    corner = m.add(CMD_NAV_WAYPOINT, at=(0.0, 3000.0))
    m.add(CMD_NAV_WAYPOINT, at=(2000.0, 3000.0))       # 90-degree turn at `corner`
    _start(a, m)
    events, s = fly(a, 200.0)
    at = {e.seq: t for t, e in _of(events, "reached")}
    row = {k: s[np.searchsorted(s[:, 0], at[k])] for k in (straight, corner)}
    assert 3000.0 - row[corner][2] == pytest.approx((1 / math.pi) * 0.75 * 15.0 * 23.5, abs=5.0)
    assert abs(1500.0 - row[straight][2]) < 5.0           # 0-degree turn: at the point itself


def test_ardupilot_waypoint_own_acceptance_radius_overrides_turn_distance():
    # AP_Mission keeps NAV_WAYPOINT p2 as LOWBYTE(p1), verify_nav_wp's acceptance distance:
    # with 1 m the 90-degree corner is left only at its finish line, not ~84 m before it
    a = _airborne(start_heading_deg=0.0)
    m = Mission("ardupilot")
    corner = m.add(CMD_NAV_WAYPOINT, p2=1.0, at=(0.0, 1500.0))
    m.add(CMD_NAV_WAYPOINT, at=(2000.0, 1500.0))
    _start(a, m)
    events, s = fly(a, 120.0)
    t = next(t for t, e in _of(events, "reached") if e.seq == corner)
    row = s[np.searchsorted(s[:, 0], t)]
    assert 1500.0 - 1.0 < row[2] < 1500.0 + 5.0          # the finish line (10 Hz checks, 0.1 s samples)
    assert abs(row[1]) < 3.0                             # on the line, not cutting the corner


@pytest.mark.parametrize("personality", BOTH)
def test_rewritten_current_loiter_takes_effect_when_restarted(personality):
    """ArduPlane flies its in-memory copy of the current nav command: a re-uploaded loiter
    (AP_Mission::replace_cmd "will have no effect until the command is restarted") changes the
    circle only at MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT. PX4 re-reads a changed mission
    at once (navigator MissionBase::onMissionUpdate)."""
    a = _airborne(personality)
    m = Mission(personality)
    lo = m.add(CMD_NAV_LOITER_UNLIM, p3=-200.0, at=(0.0, 0.0))
    _start(a, m)
    fly(a, 200.0)
    before = float(np.median(radii(fly(a, 40.0)[1], (0.0, 0.0), a.time_s - 40.0)))
    m.items[lo] = replace(m.items[lo], param3=-150.0)
    a.set_mission(list(m.items))
    _, s = fly(a, 120.0)
    kept = float(np.median(radii(s, (0.0, 0.0), a.time_s - 40.0)))
    assert a.set_current(lo)
    _, s = fly(a, 160.0)
    after = float(np.median(radii(s, (0.0, 0.0), a.time_s - 40.0)))
    assert after == pytest.approx(before - 50.0, abs=3.0)
    if personality == "ardupilot":
        assert kept == pytest.approx(before, abs=0.5)       # no effect until restarted
    else:
        assert kept == pytest.approx(after, abs=0.5)


def test_ardupilot_slopes_the_climb_along_the_leg():
    # setup_alt_slope(): above 20 m the target altitude changes linearly along the leg from the
    # previous waypoint's (ArduPlane SITL logs: 40-60 m halfway along a 30 -> 100 m leg), unless
    # ALT_SLOPE_MIN is 0 (then as fast as TECS climbs)
    def halfway_alt(slope_min):
        a = make("ardupilot", start_heading_deg=0.0)
        a.params["ALT_SLOPE_MIN"] = slope_min
        m = Mission("ardupilot")
        m.add(CMD_NAV_TAKEOFF, alt=30.0)
        m.add(CMD_NAV_WAYPOINT, at=(0.0, 2500.0), alt=100.0)
        _start(a, m)
        _, s = fly(a, 200.0, until=lambda ac: ac.north_m > 1300.0)
        return s[-1, 3]
    assert 55.0 < halfway_alt(15.0) < 75.0
    assert halfway_alt(0.0) > 95.0


def test_sitl_wind_profile_is_weaker_near_the_ground():
    # ArduPilot SITL (SIM_WIND_T 0): wind speed * sqrt(height / 60 m) below 60 m; the take-off
    # to 30 m drifts less downwind with it than in the fake's default uniform wind
    def drift(t_alt):
        a = make("ardupilot", start_heading_deg=0.0, wind_speed_mps=6.0, wind_from_deg=270.0)
        a.params["SIM_WIND_T_ALT"] = t_alt
        m = Mission("ardupilot")
        to = m.add(CMD_NAV_TAKEOFF, alt=30.0)
        m.add(CMD_NAV_WAYPOINT, at=(0.0, 2500.0), alt=30.0)
        _start(a, m)
        events, s = fly(a, 60.0)
        t = next(t for t, e in _of(events, "reached") if e.seq == to)
        return float(s[np.searchsorted(s[:, 0], t), 1])
    uniform, profile = drift(0.0), drift(60.0)
    assert uniform > 3.0                                  # east, downwind
    assert 0.3 * uniform < profile < 0.85 * uniform
