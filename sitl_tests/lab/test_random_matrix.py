"""The randomized lab matrix (lab.scenarios.random_cells): deterministic for a seed, covering the
stated ranges over many seeds, and every cell a scenario the planner takes with its crew's
interval and late aircraft. No SITL. Planning a cell (make_plan in the sensor-radius search)
is fast; building a one-at-a-time launch's missions is not (56-385 s a cell on the shared
machine), so the missions are built for one cell only, marked slow."""

from __future__ import annotations

import tomllib

import pytest

from convoy_mav.lab import fidelity
from convoy_mav.lab.scenarios import (BEARING_DEG, DISTANCE_M, FIELD_M, INTERVAL_S, LATE_S, N_RANGE, WIND_MPS,
                                      RandomCell, random_cell_toml, random_cells)

SEEDS = range(1, 201)


def test_same_seed_same_cells_and_cell_k_independent_of_how_many():
    a = random_cells(2026, 8)
    assert a == random_cells(2026, 8)
    assert random_cells(2026, 3) == a[:3]
    assert random_cells(2027, 8) != a
    assert [c.name for c in a] == [f"rnd2026-{k:02d}" for k in range(8)]


def test_cells_cover_the_stated_ranges_over_many_seeds():
    cells = [c for s in SEEDS for c in random_cells(s, 4)]

    def spans(vals, lo, hi, frac=0.9):
        assert all(lo <= v <= hi for v in vals), (lo, hi, min(vals), max(vals))
        assert max(vals) - min(vals) >= frac * (hi - lo), (lo, hi, min(vals), max(vals))

    spans([c.convoy_bearing_deg for c in cells], *BEARING_DEG)
    spans([c.convoy_distance_m for c in cells], *DISTANCE_M)
    spans([c.interval_s for c in cells], *INTERVAL_S)
    spans([c.late_s for c in cells], *LATE_S)
    spans([c.wind_mps for c in cells], *WIND_MPS)
    spans([c.wind_from_deg for c in cells], 0.0, 360.0)
    spans([c.field_m for c in cells], *FIELD_M)
    spans([c.runway_heading_deg for c in cells if c.runway_heading_deg is not None], 0.0, 360.0)
    assert {c.n_target for c in cells} == set(range(N_RANGE[0], N_RANGE[1] + 1))
    assert {c.spare for c in cells} == {True, False}
    assert {c.direction for c in cells} == {"cw", "ccw"}
    assert {c.runway_heading_deg is None for c in cells} == {True, False}     # into the wind, or random
    for c in cells:
        assert 0 <= c.late_index < c.count and c.late_aircraft == f"uav{c.late_index + 1}"
        assert c.count == c.n_target + (1 if c.spare else 0)


def _plan(cell: RandomCell):
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import parse_scenario

    return make_plan(parse_scenario(tomllib.loads(random_cell_toml(cell))))


@pytest.mark.parametrize("seed", [11, 2026])
def test_every_cell_plans_with_its_n_interval_and_sitl_autopilot(seed):
    for cell in random_cells(seed, 2):
        sc = tomllib.loads(random_cell_toml(cell))
        plan = _plan(cell)
        assert plan.n_required == cell.n_target and plan.n_aircraft == cell.count, cell.describe()
        assert N_RANGE[0] <= plan.n_required <= N_RANGE[1]
        assert plan.launch_interval_s == cell.interval_s
        assert plan.launch_alt_amsl_m == cell.field_m
        assert sc["plan"]["direction"] == cell.direction
        # the SITL's plane.parm, as the fixed matrix has it: plans match what the SITL flies
        assert sc["autopilot"] == {"navl1_period_s": 15, "sitl_pitot": True, "sitl_earth": True,
                                   "roll_limit_deg": 65, "roll_time_constant_s": 0.25, "compensate_radius": True}
        if cell.runway_heading_deg is None:
            assert "heading_deg" not in sc["launch"]
            if cell.wind_mps >= 2.0:
                assert plan.launch_heading_deg == pytest.approx(round(cell.wind_from_deg) % 360)
        else:
            assert plan.launch_heading_deg == pytest.approx(cell.runway_heading_deg)
        assert cell.late_aircraft in {a.name for a in plan.aircraft}


def test_the_dry_run_takes_every_cells_crew_options():
    """What lab.fidelity flies a random cell with: the scheduled start, ground release, the late
    aircraft late, the landing (DryRunOptions.check refuses what cannot be flown together)."""
    from convoy_mav.dryrun.run import DryRunOptions

    for cell in random_cells(9, 30):
        opts = DryRunOptions(start="scheduled", timing="release", late_s=dict(cell.late), land=True)
        opts.check()
        assert set(opts.late_s) <= {f"uav{k + 1}" for k in range(cell.count)}
        assert all(0 < v <= LATE_S[1] for v in opts.late_s.values())


@pytest.mark.slow
def test_one_cell_builds_missions_for_the_crew_launch():
    """The missions of a one-at-a-time launch (ground release from the holds): one take-off every
    interval, in crew order. Slow: building a crew launch's missions took 19 s (quiet) to 300 s and
    more (loaded CI) for the cell flown on SITL, rnd2026-11, so that cell made cheaper: the
    matrix's shortest interval (30 s: fewer join cycles tried before the last aircraft, launched
    last, reaches its slot) and still air (the wind-aware circle timing is the expensive part);
    6 s on the loaded 2-core machine (2026-12-20). Still the smallest fleet, its late aircraft."""
    from dataclasses import replace

    from convoy_mav.missions.build import build_missions

    flown = random_cells(2026, 12)[11]        # 3 aircraft, every 59 s, uav1 114 s late (flown on SITL)
    assert flown.count == 3 and flown.late
    cell = replace(flown, interval_s=INTERVAL_S[0], wind_mps=0.0)
    plan = _plan(cell)
    assert plan.launch_interval_s == cell.interval_s == 30.0
    fleet = build_missions(plan, timing="release")[0]
    assert len(fleet.flights) == cell.count
    assert [f.name for f in fleet.flights] == [a.name for a in plan.aircraft]
    # in crew order: aircraft k takes off k intervals after the first
    assert [f.t_launch_s for f in fleet.flights] == pytest.approx([k * cell.interval_s for k in range(cell.count)])


def test_fidelity_reads_reports_with_and_without_separation_and_landing():
    bare = fidelity.summarise({"coverage": {"covered_fraction": 1.0, "longest_gap_s": 0.0}, "aircraft": []})
    assert bare["closest_m"] is None and bare["landed"] is None and bare["separated"] is None
    rep = {"coverage": {"covered_fraction": 0.999, "longest_gap_s": 0.4}, "window_s": [300.0, 800.0],
           "aircraft": [{"aircraft": "uav1", "slot_error_s": 0.3, "relative_slot_error_s": -0.1}],
           "separation": {"separated": True, "closest": {"pair": ["uav1", "uav2"], "phases": ["hold", "climb"],
                                                         "t_s": 50.0, "horizontal_m": 30.0, "vertical_m": 40.0},
                          "by_phase": {"hold": {"horizontal_m": 30.0, "vertical_m": 40.0, "pair": ["uav1", "uav2"]},
                                       "takeoff": None}},
           "landing": {"all_landed": False, "closest_approach_m": 80.0,
                       "aircraft": [{"landed": True}, {"landed": False}]}}
    s = fidelity.summarise(rep)
    assert s["closest_m"] == 50.0 and s["closest_h_m"] == 30.0 and s["separated"] is True
    assert s["landed"] is False and s["landed_count"] == [1, 2] and s["landing_closest_m"] == 80.0
    assert s["window_s"] == [300.0, 800.0] and s["slot_errors_s"] == {"uav1": [0.3, -0.1]}
    real, fake = dict(s), dict(s, covered=0.97, closest_m=65.0)
    out = fidelity.disagreements({"c": {"real scheduled": real, "fake scheduled": fake}})
    assert len(out) == 2 and "coverage" in out[0] and "closest approach" in out[1]
    table = fidelity.crew_table({"c": {"real scheduled": real}}).splitlines()
    assert table[2] == "| c | 99.90, 0.4, 30/40, NO 1/2, 0.10 | not run |"


def test_fidelity_bad_input_is_one_line(capsys):
    assert fidelity.main(["--seed", "3"]) == 2
    assert fidelity.main(["--random", "2", "--seed", "3", "--cell", "nope", "--fake-only"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "Traceback" not in "".join(err)
    with pytest.raises(SystemExit):
        fidelity.main(["--random", "zero"])


def test_fidelity_lists_the_cells_with_the_seed(capsys):
    assert fidelity.main(["--random", "3", "--seed", "42", "--list"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "randomized matrix: seed 42, 3 cell(s)"
    assert [line.split(":")[0] for line in out[1:]] == ["rnd42-00", "rnd42-01", "rnd42-02"]


def test_sitl_fleet_stands_where_the_crew_brief_says():
    """One runway heading for every SITL, the crew brief's (plan.json `crew`), never the
    per-aircraft headings only the plan knows."""
    import json
    from pathlib import Path

    from convoy_mav.lab.sitl_dryrun import crew_stand, crew_stand_of

    doc = json.loads((Path(__file__).resolve().parents[2] / "missions/examples/default/plan.json").read_text())
    stands = crew_stand_of(doc)
    assert len(stands) == len(doc["aircraft"]) and len({s[3] for s in stands}) == 1
    assert stands[0] == (doc["crew"]["launch"][0]["lat_deg"], doc["crew"]["launch"][0]["lon_deg"],
                         doc["crew"]["launch"][0]["alt_amsl_m"], doc["crew"]["heading_deg"])
    plan = _plan(random_cells(2026, 1)[0])
    assert crew_stand(plan) == (plan.launch_lat_deg, plan.launch_lon_deg, plan.launch_alt_amsl_m,
                                plan.launch_heading_deg % 360.0)
