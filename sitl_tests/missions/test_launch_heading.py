"""A common launch heading (runway / catapult direction) in the timeline: the L1 line capture after
take-off, the flown staging radius formula against the real ArduPlane logs, and the missions flown
by the project's simulated ArduPlane / PX4 launched on that heading instead of lined up."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from convoy_mav.geo import geodetic2enu
from convoy_mav.missions import build as B
from convoy_mav.missions import timeline as tl

from mission_fixtures import fly_mission, plan_for

SIM_ROLL_LIMIT_DEG = 45.0     # ArduPlane ROLL_LIMIT_DEG default, which the fake vehicles use


def _capture(delta_deg: float, course_deg: float = 0.0, wind=(0.0, 0.0), v=23.0):
    o = tl.Options()
    return tl.line_capture(int(round(delta_deg * 100)), int(round(course_deg * 100)), v, wind[0], wind[1],
                           o.l1_period_s, o.l1_damping, o.launch_turn_roll_deg, o.turn_efficiency, o.roll_tau_s)


def test_line_capture_costs_more_the_larger_the_turn():
    v = 23.0
    loss = {d: _capture(d, v=v)[0] - _capture(d, v=v)[1] / v for d in (0, 20, 45, 90, 135, 170)}
    vals = [loss[d] for d in sorted(loss)]
    assert all(b > a for a, b in zip(vals, vals[1:])), loss
    assert abs(loss[0]) < 0.1
    # symmetric in still air
    assert _capture(-90, v=v) == pytest.approx(_capture(90, v=v), abs=0.05)
    # never better than turning at the roll limit (radius V^2/(k g tan 45)) and coming straight back:
    # a U-turn must at least cover half that circle while making no progress along the line
    o = tl.Options()
    r_min = v * v / (o.turn_efficiency * 9.80665 * math.tan(math.radians(o.launch_turn_roll_deg)))
    assert loss[170] >= math.pi * r_min / v


def test_settled_loiter_radius_reproduces_the_real_logs():
    # shared/data/arduplane: commanded 150 / 200 / 300 m, loiter_radius() x1.0097 (barometer at
    # 100 m, armed before the field elevation was known), 23.5 m/s ground speed in still air
    o = tl.Options()
    for cmd, flown in ((150, 158.1), (200, 206.9), (300, 306.1)):
        assert tl.settled_loiter_radius_m(cmd * 1.0097, 23.5, o) == pytest.approx(flown, abs=0.5)


_COMMON_PLANS: dict = {}


def _common_plan(scenario):
    """The plan of a scenario file (a common start: conftest.default_common), cached by its text."""
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import load_scenario

    key = scenario.read_text()
    if key not in _COMMON_PLANS:
        _COMMON_PLANS[key] = make_plan(load_scenario(scenario))
    return _COMMON_PLANS[key]


def _built_on_heading(name: str, heading_deg: float | None, default_common=None):
    """Missions of a bundled scenario built with Options.launch_heading_deg=heading_deg (None: each
    aircraft lined up on its own arrival line), flown by fly_mission from T0. missions/default.toml
    launches one aircraft every 30 s, so "default" takes default_common (every aircraft at T0):
    these tests time the missions' own timing (px4.toml is a common start itself)."""
    if name == "default":
        assert default_common is not None, "pass the default_common fixture for the default scenario"
        plan = _common_plan(default_common)
        assert B.launch_interval_s(plan) == 0.0
    else:
        plan = plan_for(name)
        assert B.launch_interval_s(plan) == 0.0, f"{name}.toml is no longer a common start"
    opts = replace(B.options_from_plan(plan), launch_heading_deg=heading_deg)
    fleet, missions, seqs = B.build_missions(plan, fleet=B.build_fleet(plan, opts))
    return plan, fleet, missions, seqs


def _first_entry_error_s(plan, ap, f, items, seqs, launch_heading_deg: float) -> float:
    """Fly one mission in the simulated autopilot launched on launch_heading_deg; the flown minus
    planned time of the first entry into the convoy disk from the protection circle."""
    planned = f.entry_times_s[0]
    entries = fly_mission(plan, ap, f, items, seqs, start_heading_deg=launch_heading_deg,
                          max_bank_deg=SIM_ROLL_LIMIT_DEG, t_end_s=planned + 15.0)
    assert entries, f"{ap.name} never entered the convoy disk from its circle"
    return min(entries, key=lambda t: abs(t - planned)) - planned


@pytest.mark.parametrize("name", ["default", "px4"])
def test_fleet_launched_on_one_heading_flies_the_timeline(name, default_common):
    plan, fleet, missions, seqs = _built_on_heading(name, 0.0, default_common)
    assert not [w for w in fleet.warnings if "below its transit altitude" in w], fleet.warnings
    for ap, f in zip(plan.aircraft, fleet.flights):
        assert f.takeoff_heading_deg == 0.0
        # ArduPlanes share a departure leg and may turn more at its end (build._join_cost_s)
        limit = B.DEPARTURE_TURN_MAX_DEG if ap.autopilot == "ardupilot" else B.LAUNCH_TURN_MAX_DEG
        assert abs(f.launch_turn_deg) <= limit + 1e-9
        tk = missions[ap.name][seqs[ap.name]["takeoff"]]        # on the heading (PX4 flies toward it)
        e, n, _ = geodetic2enu(tk.x / 1e7, tk.y / 1e7, 0.0, plan.launch_lat_deg, plan.launch_lon_deg, 0.0)
        assert abs(e) < 0.5 and n > 50.0
    errs = np.array([_first_entry_error_s(plan, ap, f, missions[ap.name], seqs[ap.name], 0.0)
                     for ap, f in zip(plan.aircraft, fleet.flights)])
    # the common part (take-off model, tracking offsets) cancels in the spacing; what each aircraft
    # adds on its own is what the phase keeper would have to remove
    assert np.all(np.abs(errs - errs.mean()) <= 1.0), errs
    assert np.all(np.abs(errs) <= 8.0), errs


def test_a_plan_without_a_heading_launches_every_aircraft_on_the_one_it_states(default_common):
    # today's rule: a scenario without [launch] heading_deg gets ONE runway heading from the plan
    # (into the wind from 2 m/s; default.toml has no wind: toward the convoy), stated in the plan;
    # every aircraft takes off on it and the timeline flies that climb-out
    src = default_common.with_name("default-no-heading.toml")
    src.write_text("\n".join(ln for ln in default_common.read_text().splitlines()
                             if not ln.strip().startswith("heading_deg")) + "\n")
    plan = _common_plan(src)
    assert plan.scenario.launch.heading_deg is None and plan.scenario.wind.speed_mps < 2.0
    assert plan.launch_heading_from.startswith("toward the convoy"), plan.launch_heading_from
    e, n, _ = geodetic2enu(plan.convoy_lat_deg, plan.convoy_lon_deg, 0.0, plan.launch_lat_deg, plan.launch_lon_deg, 0.0)
    assert plan.launch_heading_deg == pytest.approx(round(math.degrees(math.atan2(e, n))) % 360.0)
    heading = plan.launch_heading_deg
    fleet, missions, seqs = B.build_missions(plan)            # the plan's own options: no override
    assert fleet.options.launch_heading_deg == heading
    for ap, f in zip(plan.aircraft, fleet.flights):
        assert f.takeoff_heading_deg == heading, (ap.name, f.takeoff_heading_deg, heading)
    errs = np.array([_first_entry_error_s(plan, ap, f, missions[ap.name], seqs[ap.name], heading)
                     for ap, f in zip(plan.aircraft, fleet.flights)])
    assert np.all(np.abs(errs - errs.mean()) <= 1.0), errs
    assert np.all(np.abs(errs) <= 8.0), errs


def test_lined_up_plan_launched_otherwise_is_late(default_common):
    # the same fleet planned lined up (Options.launch_heading_deg=None: each aircraft's own heading
    # onto its arrival line; no plan picks that today, every plan states one runway heading) but
    # launched north: an aircraft planned ~85 deg off north loses its climb-out and a 90 deg turn,
    # which the lined-up timeline does not know about
    plan, fleet, missions, seqs = _built_on_heading("default", None, default_common)
    i = next(k for k, f in enumerate(fleet.flights) if abs(((f.takeoff_heading_deg + 180) % 360) - 180) > 70)
    ap, f = plan.aircraft[i], fleet.flights[i]
    lined = _first_entry_error_s(plan, ap, f, missions[ap.name], seqs[ap.name], f.takeoff_heading_deg)
    north = _first_entry_error_s(plan, ap, f, missions[ap.name], seqs[ap.name], 0.0)
    assert north - lined > 5.0, (lined, north)


def test_ardupilot_fleet_shares_its_departure_leg(default_common):
    # launched on one heading, every ArduPlane flies the same path to a departure waypoint W on
    # it (take-off drift, climb and near-ground wind common to the fleet) and turns there
    plan, fleet, missions, seqs = _built_on_heading("default", 0.0, default_common)
    opts = fleet.options
    d_run = opts.takeoff_ground_run_m + (opts.takeoff_alt_m - 5.0) / opts.takeoff_climb_gradient
    for ap, f in zip(plan.aircraft, fleet.flights):
        assert f.departure is not None
        assert f.departure[0] == pytest.approx(f.launch[0], abs=1e-6)           # due north
        assert f.departure[1] - f.launch[1] == pytest.approx(d_run + B.ARDUPILOT_DEPARTURE_M, abs=1e-6)
        assert f.t_takeoff_done_s < f.t_departure_s < f.t_arrive_s
        items, where = missions[ap.name], seqs[ap.name]
        w = items[where["departure"]]
        assert where["takeoff"] < where["departure"] < where["staging_arrive"]
        assert w.command == 16 and w.param2 == 1.0 and w.z == f.transit_alt_m   # 1 m acceptance
        e, n, _ = geodetic2enu(w.x / 1e7, w.y / 1e7, 0.0, plan.launch_lat_deg, plan.launch_lon_deg, 0.0)
        assert abs(e) < 0.5 and n == pytest.approx(d_run + B.ARDUPILOT_DEPARTURE_M, abs=0.5)
        # the turn is made at W: the line to A starts there
        crs = math.degrees(math.atan2(f.arrive[0] - f.departure[0], f.arrive[1] - f.departure[1]))
        assert ((crs + 180) % 360 - 180) == pytest.approx(-f.launch_turn_deg, abs=1e-6)
    # PX4 turns where its take-off item ends, as before
    plan, fleet, missions, seqs = _built_on_heading("px4", 0.0)
    assert all(f.departure is None for f in fleet.flights)
    assert all("departure" not in w for w in seqs.values())


def _lab_cell_entries(cell_name: str, **overrides):
    """(relative first-entry errors s, handoff slack s) of a lab matrix cell's missions flown
    by the fake ArduPlane set up like ArduPilot SITL (lab.arduplane.SITL_LIKE_PARAMS)."""
    import tomllib

    from convoy_mav.lab.arduplane import SITL_LIKE_PARAMS
    from convoy_mav.lab.scenarios import MATRIX, cell_toml
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import parse_scenario

    cell = next(c for c in MATRIX if c.name == cell_name)
    plan = make_plan(parse_scenario(tomllib.loads(cell_toml(cell))))
    opts = replace(B.options_from_plan(plan), **overrides)
    fleet, missions, seqs = B.build_missions(plan, fleet=B.build_fleet(plan, opts))
    errs = []
    for ap, f in zip(plan.aircraft, fleet.flights):
        planned = f.entry_times_s[0]
        entries = fly_mission(plan, ap, f, missions[ap.name], seqs[ap.name], start_heading_deg=0.0,
                              max_bank_deg=plan.scenario.aircraft.max_bank_deg, t_end_s=planned + 15.0,
                              params=SITL_LIKE_PARAMS)
        assert entries, ap.name
        errs.append(min(entries, key=lambda t: abs(t - planned)) - planned)
    errs = np.array(errs)
    return errs - errs.mean(), plan.handoff_slack_s


def test_shared_departure_cuts_the_entry_errors_of_a_two_percent_cell_in_wind():
    # the lab's thinnest windy cell (sea level, 2 % slack: 0.23 s per handoff, 6 m/s wind), flown
    # by the fake ArduPlane set up like the SITL (its altitude slope, near-ground wind, roll):
    # turning where the take-off completes, the entries relative to the fleet spread over ~2.3 s
    # (ArduPilot SITL: 2.3 s); departing together, over ~0.4 s (SITL: 0.5-0.7 s)
    rel, slack = _lab_cell_entries("field0-slack2-wind6")
    rel_old, _ = _lab_cell_entries("field0-slack2-wind6", departure_m=0.0)
    assert np.abs(rel_old).max() > 3.0 * slack, rel_old
    assert np.abs(rel).max() < 0.3 * np.abs(rel_old).max(), (rel, rel_old)
    assert np.abs(rel).max() < 1.5 * slack, (rel, slack)


def test_capture_in_wind_is_interpolated_in_course_not_rounded():
    # in 6 m/s wind the capture's time loss changes by up to ~0.07 s per degree of line course:
    # a course 2.5 deg off the 5 deg grid, rounded, was 0.17 s off (ArduPilot SITL showed it)
    o = replace(tl.Options(), launch_turn_roll_deg=65.0, roll_tau_s=0.25)
    v, wind = 22.2, (6.0, 0.0)
    for course_deg, delta_deg in ((67.1, -22.9), (77.9, -12.1), (27.8, 62.2)):
        c = math.radians(course_deg)
        gs = v + wind[0] * math.cos(c)             # nearly: the loss compares like with like
        exact = tl.line_capture(int(round(delta_deg * 100)), int(round(course_deg * 100)), v, *wind,
                                o.l1_period_s, o.l1_damping, o.launch_turn_roll_deg, o.turn_efficiency, o.roll_tau_s,
                                o.roll_rate_max_dps)
        t, x = tl.capture_interp(math.radians(delta_deg), c, v, wind, o)
        assert (t - x / gs) == pytest.approx(exact[0] - exact[1] / gs, abs=0.03), course_deg
