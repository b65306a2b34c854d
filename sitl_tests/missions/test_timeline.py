"""Mission geometry and timing: circle centres, radius signs, tangential joins, entry spacing in both
timing forms, and the missions flown by the project's simulated ArduPlane / PX4 (convoy_mav.sim,
L1 guidance, each autopilot's loiter-exit rules) against the planned timeline."""

from __future__ import annotations

import math

import numpy as np
import pytest

from convoy_mav.geo import geodetic2enu
from convoy_mav.missions import commands as C
from convoy_mav.missions import timeline as tl

from mission_fixtures import built, fly_mission

SCEN = ["default", "px4", "windy"]


@pytest.mark.parametrize("name", SCEN)
def test_loiter_centres_and_radius_sign(name):
    plan, fleet, missions, seqs = built(name)
    R, r = plan.turn_radius_m, plan.sensor_radius_m
    want = math.sqrt(R * R - r * r)                  # centre distance, section IV
    wind = (fleet.options.wind_e_mps, fleet.options.wind_n_mps)
    for ap, f in zip(plan.aircraft, fleet.flights):
        it = missions[ap.name][seqs[ap.name]["circle"]]
        assert it.command == C.NAV_LOITER_UNLIM
        # the circle flown is the plan's (centre distance of section IV) ...
        assert abs(math.hypot(*f.circle_center) - want) <= 0.5, (ap.name, f.circle_center, want)
        # ... and the item commands its centre moved back by the autopilot's offset in this wind
        e, n, _u = geodetic2enu(it.x / 1e7, it.y / 1e7, plan.convoy_alt_amsl_m,
                                plan.convoy_lat_deg, plan.convoy_lon_deg, plan.convoy_alt_amsl_m)
        assert math.dist((e, n), f.circle_command_center) <= 0.05
        model = tl.loiter_at(fleet.options, ap.autopilot, ap.altitude_m)
        along, across = model.center_offset_m(abs(it.param3), clockwise=ap.direction == "cw")
        moved = math.dist((e, n), f.circle_center)
        assert moved == pytest.approx(math.hypot(along, across), abs=0.05)
        if ap.autopilot == "ardupilot" and math.hypot(*wind) > 0:
            assert 1.0 < moved < 6.0, (ap.name, moved)      # ArduPlane in wind: a few metres
        else:
            assert moved <= 0.05                            # still air, or PX4: as planned
        assert (it.param3 > 0) == (ap.direction == "cw")          # + clockwise, - counter-clockwise
        # the radius whose FLOWN circle is the plan's (planner.loiter), as the autopilot stores it
        assert abs(it.param3) == ap.commanded_radius_m
        assert abs(ap.expected_flown_radius_m - (R + plan.radius_target_offset_m)) <= 0.75
        if ap.autopilot == "ardupilot":
            assert abs(it.param3) == int(abs(it.param3)) < R   # whole metres, below R: ArduPlane widens it
        else:
            assert abs(abs(it.param3) - R) <= 0.005             # PX4 flies what it is given
        stg = missions[ap.name][seqs[ap.name]["staging"]]
        assert (stg.param3 > 0) == (ap.direction == "cw")


@pytest.mark.parametrize("name", SCEN)
@pytest.mark.parametrize("timing", ["mission", "release"])
def test_entry_spacing_is_lap_over_n(name, timing):
    plan, fleet, missions, seqs = built(name, timing)
    from convoy_mav.missions.build import flown_slots

    firsts = [min(t for t in f.entry_times_s if t >= fleet.t_join_s) for f in fleet.flights]
    gaps = np.diff(firsts)
    n = len(plan.aircraft)
    assert np.all(np.abs(gaps - plan.lap_s / n) <= 0.5), (gaps, plan.lap_s)          # the bound
    # at true airspeed the wind-to-airspeed ratio differs from the plan's, so in wind the slots drift
    # a little off an even split of the flown lap
    assert np.all(np.abs(gaps - fleet.lap_s / n) <= 0.2), (gaps, fleet.lap_s)        # the flown lap
    # and they are the plan's slots flown at true airspeed: first entry + whole (flown) laps
    offs, lap_f = flown_slots(plan, fleet.options)
    assert lap_f == fleet.lap_s
    for o, t in zip(offs, firsts):
        laps = (t - o) / lap_f
        assert abs(laps - round(laps)) * lap_f <= 0.05


@pytest.mark.parametrize("name", SCEN)
def test_join_is_tangential_and_on_the_slot(name):
    plan, fleet, missions, seqs = built(name)
    for ap, f in zip(plan.aircraft, fleet.flights):
        # J lies on the circle, the leg E->J is along the circle's direction of flight at J
        cj = (f.join[0] - f.circle_center[0], f.join[1] - f.circle_center[1])
        assert math.hypot(*cj) == pytest.approx(f.circle_radius_m, abs=1e-6)
        leg = (f.join[0] - f.exit[0], f.join[1] - f.exit[1])
        cross = cj[0] * leg[1] - cj[1] * leg[0]                    # > 0: CCW motion at J
        assert abs(cj[0] * leg[0] + cj[1] * leg[1]) <= 1e-6 * f.leg_m * f.circle_radius_m
        assert (cross > 0) == (f.direction > 0)
        # the leg leaves the staging circle tangentially at E, the arrival line touches it at A
        ce = (f.exit[0] - f.staging_center[0], f.exit[1] - f.staging_center[1])
        assert abs(ce[0] * leg[0] + ce[1] * leg[1]) <= 1e-6 * f.leg_m * f.staging_radius_m
        ca = (f.arrive[0] - f.staging_center[0], f.arrive[1] - f.staging_center[1])
        # the arrival line starts at launch, or, launched on a common heading, where the
        # climb-out on that heading ends (the NAV_TAKEOFF point; ArduPlane: the departure point)
        start = f.launch if f.launch_heading_deg is None else \
            (f.departure if f.departure is not None else f.takeoff_point)
        la = (f.arrive[0] - start[0], f.arrive[1] - start[1])
        assert abs(ca[0] * la[0] + ca[1] * la[1]) <= 1e-6 * math.hypot(*la) * f.staging_radius_m
        assert (ca[0] * la[1] - ca[1] * la[0] > 0) == (f.direction > 0)
        # at t_join the slot (phase carried by the wind-aware circle timing) is at J
        tr = tl.circle_track(f.circle_center, f.circle_radius_m, f.direction, f.airspeed_mps,
                             (fleet.options.wind_e_mps, fleet.options.wind_n_mps))
        pe, pn = tr.position_after(ap.phase_rad, f.t_join_s)
        assert math.hypot(pe - f.join[0], pn - f.join[1]) <= 0.5
        # the staging exit comes at a safe arc after arrival, and the hold numbers agree with it
        alpha = tl.sweep_rad(f.staging_center, f.arrive, f.exit, f.direction)
        assert tl.ARC_MIN_RAD - 1e-9 <= alpha <= tl.ARC_MAX_RAD + 1e-9
        st = tl.circle_track(f.staging_center, f.staging_radius_m, f.direction, f.airspeed_mps,
                             (fleet.options.wind_e_mps, fleet.options.wind_n_mps))
        phi_a = math.atan2(ca[1], ca[0])
        assert f.t_exit_s - f.t_arrive_s == pytest.approx(st.time_s(phi_a, alpha) + f.hold_turns * st.lap_s, abs=1e-6)
        assert f.hold_time_s == pytest.approx(max(0.0, f.t_exit_s - f.t_arrive_s - 0.5 * st.lap_s), abs=0.051)
        # legs long enough that PX4 enforces the exit heading (next waypoint beyond 1.2 R)
        assert math.hypot(f.join[0] - f.staging_center[0], f.join[1] - f.staging_center[1]) > 1.2 * f.staging_radius_m


def test_dialect_holds():
    _p, fleet, missions, seqs = built("default")
    for name, items in missions.items():
        assert items[0].seq == 0 and items[0].frame == 0 and items[0].command == C.NAV_WAYPOINT   # home slot
        h = items[seqs[name]["staging"]]
        assert h.command == C.NAV_LOITER_TURNS and h.param4 == 1.0 and h.param1 == int(h.param1)
        sp = items[seqs[name]["speed"]]
        assert (sp.command, sp.frame, sp.param1, sp.param2) == (C.DO_CHANGE_SPEED, 2, 0.0, 22.0)
    _p, fleet, missions, seqs = built("px4")
    for name, items in missions.items():
        assert items[0].command == C.NAV_TAKEOFF and items[0].current == 1        # no home slot
        h = items[seqs[name]["staging"]]
        assert h.command == C.NAV_LOITER_TIME and (h.param2, h.param4) == (1.0, 1.0)
        assert all(it.frame == 2 for it in items if it.command >= 176)            # DO_* in frame 2
    _p, fleet, missions, seqs = built("px4", "release")
    for name, items in missions.items():
        assert items[seqs[name]["staging"]].command == C.NAV_LOITER_UNLIM
    assert all(it.command != C.NAV_DELAY for m in missions.values() for it in m)


def test_transit_layers_keep_min_separation(default_common):
    """Tracks that would come closer than min_separation_m get distinct transit layers. All launched
    at T0 (default_common): a crew launch (missions/default.toml, every 30 s) gives each aircraft a
    hold layer of its own instead, and has no shared take-off to give notice of."""
    from dataclasses import replace

    from convoy_mav.geo import enu2geodetic
    from convoy_mav.missions import build as B
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import load_scenario

    plan = make_plan(load_scenario(default_common))
    assert B.launch_interval_s(plan) == 0.0
    fleet = B.build_fleet(plan, B.options_from_plan(plan))
    assert fleet.separation.min_m >= fleet.options.min_separation_m      # as planned: no conflict
    # ask for 100 m, and move the launch round the convoy (1.5 km out) until departures cross
    opts = replace(fleet.options, min_separation_m=100.0, layer_step_m=40.0)
    for bearing_deg in range(0, 360, 30):
        e, n = 1500.0 * math.sin(math.radians(bearing_deg)), 1500.0 * math.cos(math.radians(bearing_deg))
        lat, lon, _ = enu2geodetic(e, n, 0.0, plan.convoy_lat_deg, plan.convoy_lon_deg, plan.convoy_alt_amsl_m)
        p2 = replace(plan, launch_lat_deg=lat, launch_lon_deg=lon)
        layered = B.build_fleet(p2, opts)
        if any(layered.transit_layers):
            break
    # (the launch-point notice is about the shared take-off, not a predicted conflict)
    assert not [w for w in layered.warnings
                if ("layer" in w or "separation" in w) and "launch point" not in w], layered.warnings
    assert any("launch point" in w for w in layered.warnings)
    assert layered.separation.min_m >= 100.0, layered.separation
    raised = [i for i, layer in enumerate(layered.transit_layers) if layer]
    assert raised, "expected a transit layer for the crossing tracks"
    for i in raised:
        ap, f = p2.aircraft[i], layered.flights[i]
        assert f.transit_alt_m == pytest.approx(ap.altitude_m + 40.0 * layered.transit_layers[i])
        assert f.circle_alt_m == ap.altitude_m                            # the circle keeps its altitude
        flat = list(layered.flights)
        flat[i] = B._flight(p2, ap, opts, layered.t_join_s, ap.altitude_m)   # same flight, no layer
        sep = tl.min_separation(flat, (0.0, 0.0), t_end_s=layered.t_join_s + 5,
                                launch_clear_m=B.launch_clear_m(p2, opts), before_join_only=True)
        assert sep.min_m < 100.0 and p2.aircraft[i].name in sep.pair


def _fly(plan, ap, f, items, seqs, timing, t_end):
    """Fly one mission in the simulated autopilot; entry times into the convoy disk while circling."""
    return fly_mission(plan, ap, f, items, seqs, start_heading_deg=f.takeoff_heading_deg,
                       max_bank_deg=plan.scenario.aircraft.max_bank_deg or 45.0, t_end_s=t_end,
                       release=timing == "release")


@pytest.mark.parametrize("name", SCEN)
@pytest.mark.parametrize("timing", ["mission", "release"])
def test_simulated_autopilots_fly_the_timeline(name, timing):
    from convoy_mav.sim.kinematics import AirframeLimits

    # the simulated air is warmer than ISA (as ArduPilot SITL's): plan for the same air
    plan, fleet, missions, seqs = built(name, timing, air_temp_c=AirframeLimits().air_temp_c)
    t_end = max(f.entry_times_s[0] for f in fleet.flights) + plan.lap_s + 5
    firsts = []
    for ap, f in zip(plan.aircraft, fleet.flights):
        flown = _fly(plan, ap, f, missions[ap.name], seqs[ap.name], timing, t_end)
        planned = min(t for t in f.entry_times_s if t >= fleet.t_join_s)
        assert flown, f"{ap.name} never entered the convoy disk from its circle"
        near = min(flown, key=lambda t: abs(t - planned))
        # absolute error: mostly the takeoff run and climb, which no hold removes (timeline.py)
        assert abs(near - planned) <= 8.0, (ap.name, near, planned)
        firsts.append(near)
    gaps = np.diff(firsts)
    # spacing: what is left once the common takeoff error cancels; a timed release (form b)
    # meets an aircraft that is off its exit point E by its own arrival error
    bound = 1.5 if timing == "mission" else 3.0
    assert np.all(np.abs(gaps - plan.lap_s / len(plan.aircraft)) <= bound), gaps
