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


def _built_on_heading(name: str, heading_deg: float | None):
    plan = plan_for(name)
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
def test_fleet_launched_on_one_heading_flies_the_timeline(name):
    plan, fleet, missions, seqs = _built_on_heading(name, 0.0)
    assert not [w for w in fleet.warnings if "below its transit altitude" in w], fleet.warnings
    for ap, f in zip(plan.aircraft, fleet.flights):
        assert f.takeoff_heading_deg == 0.0
        assert abs(f.launch_turn_deg) <= B.LAUNCH_TURN_MAX_DEG + 1e-9
        tk = missions[ap.name][seqs[ap.name]["takeoff"]]        # on the heading (PX4 flies toward it)
        e, n, _ = geodetic2enu(tk.x / 1e7, tk.y / 1e7, 0.0, plan.launch_lat_deg, plan.launch_lon_deg, 0.0)
        assert abs(e) < 0.5 and n > 50.0
    errs = np.array([_first_entry_error_s(plan, ap, f, missions[ap.name], seqs[ap.name], 0.0)
                     for ap, f in zip(plan.aircraft, fleet.flights)])
    # the common part (take-off model, tracking offsets) cancels in the spacing; what each aircraft
    # adds on its own is what the phase keeper would have to remove
    assert np.all(np.abs(errs - errs.mean()) <= 1.0), errs
    assert np.all(np.abs(errs) <= 8.0), errs


def test_lined_up_plan_launched_otherwise_is_late():
    # the same fleet planned lined up (no launch heading) but launched north: uav6 (planned 85 deg)
    # loses its climb-out and a 90 deg turn, which the lined-up timeline does not know about
    plan, fleet, missions, seqs = _built_on_heading("default", None)
    i = next(k for k, f in enumerate(fleet.flights) if abs(((f.takeoff_heading_deg + 180) % 360) - 180) > 70)
    ap, f = plan.aircraft[i], fleet.flights[i]
    lined = _first_entry_error_s(plan, ap, f, missions[ap.name], seqs[ap.name], f.takeoff_heading_deg)
    north = _first_entry_error_s(plan, ap, f, missions[ap.name], seqs[ap.name], 0.0)
    assert north - lined > 5.0, (lined, north)
