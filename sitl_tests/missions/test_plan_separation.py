"""Separation in every phase, on the plan's timeline (missions.separation, pure): constructed
flights that cross, the launch-area rule, aircraft standing on the ground, and the default plan."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from convoy_mav.missions import timeline as tl
from convoy_mav.missions.separation import (
    GROUND, SeparationCheck, check_flights, closest_approaches, flight_phases, plan_separation)

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
STILL = (0.0, 0.0)


def straight(name: str, index: int, launch, to, alt_m: float, *, v_mps: float = 20.0,
             t_launch_s: float = 0.0) -> tl.Flight:
    """A flight that starts airborne at `launch` (no take-off item) and flies straight to its
    staging arrival `to` at alt_m (the transit leg W -> A, W at the launch point), holding there
    long after the span the tests look at."""
    t_arr = t_launch_s + math.dist(launch, to) / v_mps
    extra = {"t_launch_s": t_launch_s} if t_launch_s else {}
    return tl.Flight(index=index, name=name, direction=1, airspeed_mps=v_mps, circle_alt_m=alt_m,
                     transit_alt_m=alt_m, launch=launch, takeoff_point=launch, arrive=to,
                     staging_center=(to[0], to[1] + 100.0), staging_radius_m=100.0, exit=to, join=to,
                     circle_center=(to[0], to[1] + 100.0), circle_radius_m=100.0, leg_m=0.0, hold_turns=0,
                     hold_time_s=0.0, staging_lap_s=2 * math.pi * 100.0 / v_mps,
                     t_takeoff_done_s=t_launch_s, t_arrive_s=t_arr, t_exit_s=t_arr + 1000.0,
                     t_join_s=t_arr + 2000.0, entry_times_s=(), exit_error_bound_s=0.0,
                     departure=launch, t_departure_s=t_launch_s, **extra)


def crossing(alt_b_m: float) -> list[tl.Flight]:
    """uav1 east along n = 0, uav2 north along e = 0, both over the origin at t = 100 s."""
    return [straight("uav1", 0, (-2000.0, 0.0), (2000.0, 0.0), 100.0),
            straight("uav2", 1, (0.0, -2000.0), (0.0, 2000.0), alt_b_m)]


def check(flights, **kw) -> SeparationCheck:
    kw.setdefault("t_end_s", 180.0)
    return check_flights(flights, STILL, min_horizontal_m=50.0, min_vertical_m=30.0, **kw)


def test_two_flights_crossing_at_one_altitude_are_a_conflict_named_with_time_and_phase():
    sep = check(crossing(100.0))
    c = sep.closest
    assert not sep.separated and not c.separated
    assert c.pair == ("uav1", "uav2") and c.phases == ("transit", "transit")
    assert c.t_s == pytest.approx(100.0, abs=0.051)
    assert c.horizontal_m < 1.5 and c.vertical_m == 0.0
    assert [p for p, _ in sep.conflicts] == ["transit"]
    d = sep.as_dict()
    assert d["closest"]["pair"] == ["uav1", "uav2"] and d["closest"]["separated"] is False
    assert d["by_phase"]["transit"]["t_s"] == pytest.approx(100.0, abs=0.051)
    assert d["not_judged_within_m"] == 0.0 and "judged wherever both are airborne" in d["rule"]
    assert "BELOW THE MINIMUM" in sep.summary_lines()[0] and "uav1 (transit) and uav2 (transit)" in sep.summary_lines()[0]


def test_the_same_crossing_40_m_apart_vertically_is_separated_and_20_m_is_not():
    sep = check(crossing(140.0))
    assert sep.separated and not sep.conflicts
    c = sep.closest        # least separated: over the crossing, 40 m above (margin 40/30)
    assert c.t_s == pytest.approx(100.0, abs=0.051) and c.vertical_m == pytest.approx(40.0)
    assert c.margin == pytest.approx(40.0 / 30.0, abs=0.01)
    low = check(crossing(120.0))
    assert not low.separated and low.closest.vertical_m == pytest.approx(20.0)
    # the horizontal conflict lasts while within 50 m: 50 / (20 m/s * sqrt 2) s either side
    assert low.closest.horizontal_m < 1.5


def test_vertical_minimum_zero_means_only_horizontal_distance_separates():
    sep = check_flights(crossing(400.0), STILL, min_horizontal_m=50.0, min_vertical_m=0.0, t_end_s=180.0)
    assert not sep.separated and sep.closest.vertical_m == pytest.approx(300.0)


def test_launch_area_is_not_judged_when_everyone_leaves_one_point_at_t0():
    # both leave the origin at T0 at 100 m, one east, one north: 0 m apart at the start
    fl = [straight("uav1", 0, (0.0, 0.0), (3000.0, 0.0), 100.0), straight("uav2", 1, (0.0, 0.0), (0.0, 3000.0), 100.0)]
    everywhere = check(fl, t_end_s=60.0)
    assert not everywhere.separated and everywhere.closest.t_s == 0.0 and everywhere.closest.horizontal_m == 0.0
    clear = check(fl, t_end_s=60.0, not_judged_within_m=300.0)
    # judged once both are 300 m out: 300 * sqrt 2 apart
    assert clear.separated and clear.closest.horizontal_m == pytest.approx(300.0 * math.sqrt(2), abs=3.0)
    assert clear.closest.t_s == pytest.approx(15.0, abs=0.11)
    assert "not judged within 300 m of the launch point" in clear.rule()


@pytest.mark.skipif("t_launch_s" not in tl.Flight.__dataclass_fields__, reason="timeline without take-off slots")
def test_an_aircraft_standing_on_the_ground_before_its_slot_does_not_count():
    # uav1 passes low (10 m) over uav2's launch point at t = 100 s; uav2 takes off only at 150 s
    fl = [straight("uav1", 0, (-2000.0, 0.0), (2000.0, 0.0), 10.0),
          straight("uav2", 1, (0.0, 0.0), (0.0, 3000.0), 100.0, t_launch_s=150.0)]
    ph = flight_phases(fl[1], np.array([0.0, 149.9, 150.1]))
    assert list(ph) == [GROUND, GROUND, "transit"]
    sep = check(fl)
    # only from 150 s on: uav1 is then 1000 m east of uav2
    assert sep.separated and sep.closest.t_s >= 150.0 and sep.closest.horizontal_m > 990.0


def test_closest_approach_per_phase_counts_a_pair_for_each_of_its_phases():
    t = np.arange(0.0, 4.0, 1.0)
    pos = np.zeros((3, 4, 3))
    pos[1, :, 0] = [200.0, 100.0, 40.0, 300.0]      # b comes 40 m from a at t = 2 (b in "release")
    pos[2, :, 0] = [-90.0, -90.0, -90.0, -90.0]     # c 90 m from a throughout
    phase = np.array([["hold"] * 4, ["hold", "hold", "release", "release"], ["circle"] * 4], dtype=object)
    sep = closest_approaches(t, ["a", "b", "c"], pos, np.ones((3, 4), bool), phase,
                             min_horizontal_m=50.0, min_vertical_m=30.0)
    assert sep.closest.pair == ("a", "b") and sep.closest.t_s == 2.0 and sep.closest.phases == ("hold", "release")
    assert sep.by_phase["hold"].horizontal_m == 40.0 and sep.by_phase["release"].horizontal_m == 40.0
    assert sep.by_phase["circle"].pair == ("a", "c") and sep.by_phase["circle"].horizontal_m == 90.0
    assert set(sep.by_phase) == {"hold", "release", "circle"}
    # an aircraft not airborne is never part of an approach
    air = np.ones((3, 4), bool)
    air[1, 2] = False
    assert closest_approaches(t, ["a", "b", "c"], pos, air, phase, min_horizontal_m=50.0,
                              min_vertical_m=30.0).by_phase["release"].t_s == 3.0   # a-b 300 m then


@pytest.fixture(scope="module")
def default_fleet():
    from convoy_mav.missions.build import build_fleet
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import load_scenario

    plan = make_plan(load_scenario(MISSIONS / "default.toml"))
    return plan, build_fleet(plan)


def test_default_plan_is_separated_in_every_phase(default_fleet):
    plan, fleet = default_fleet
    sep = plan_separation(plan, fleet)
    assert sep.separated and sep.min_horizontal_m == 50.0 and sep.min_vertical_m == 30.0
    # the builder's own 1 s check finds the same closest approach, a little coarser
    old = fleet.separation
    assert set(sep.closest.pair) == set(old.pair)
    assert old.min_m - 2.0 <= sep.closest.distance_m <= old.min_m + 1e-6     # its figure is 3-D
    # on the shared circle six aircraft are a sixth of a lap apart: the chord 2 R sin(pi / 6) = R
    R = fleet.flights[0].circle_radius_m
    assert sep.by_phase["circle"].horizontal_m == pytest.approx(R, abs=0.5)
    assert sep.by_phase["circle"].vertical_m == 0.0
    assert {"hold", "release", "join", "circle"} <= set(sep.by_phase)
    interval = float(getattr(plan.scenario.launch, "interval_s", 0.0) or 0.0)
    if interval == 0:
        from convoy_mav.missions.build import launch_clear_m

        assert sep.not_judged_within_m == pytest.approx(launch_clear_m(plan, fleet.options))
        assert sep.by_phase["takeoff"] is None      # all of it within the launch area
    else:
        assert sep.not_judged_within_m == 0.0
