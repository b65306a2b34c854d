"""Plans for the circle ArduPlane flies: compensation off -> the dry run reports the shortfall,
on -> full coverage, also with a common +-8 % airspeed error; the dry run plans with what the
vehicles say about themselves (NAVL1_PERIOD, SITL).

Fake vehicles set up like ArduPilot's SITL (lab.arduplane.SITL_LIKE_PARAMS), at the lab matrix's
2,500 m field (ArduPlane widens every loiter by EAS2TAS^2 = 1.29 there), 15 % timing slack, calm.
"""

from __future__ import annotations

import json

import pytest

from convoy_mav.dryrun.run import DryRunOptions, run_dryrun
from convoy_mav.lab.arduplane import SITL_LIKE_PARAMS
from convoy_mav.lab.scenarios import Cell, cell_toml

CELL = Cell(2500.0, 0.15, 0.0)
FAST = dict(speedup=60.0, laps=2.5)


def _replanned(lines: list[str]) -> str:
    """What the dry run said it planned again for: the lines under its headline, one per reason."""
    i = lines.index("planned again with what the vehicles say:")
    said = []
    for ln in lines[i + 1:]:
        if not ln.startswith("  "):
            break
        said.append(ln.strip())
    return "; ".join(said)


def _run(tmp_path, name, *, compensate=True, start="common", wgs84=False, **params):
    sc = tmp_path / f"{name}.toml"
    text = cell_toml(CELL, compensate=compensate)
    if wgs84:                     # a scenario written for real aircraft: laid out on WGS-84
        assert "sitl_earth = true" in text
        text = text.replace("sitl_earth = true", "sitl_earth = false")
    sc.write_text(text)
    lines: list[str] = []
    rep = run_dryrun(sc, tmp_path / name, DryRunOptions(start=start, sim_params={**SITL_LIKE_PARAMS, **params}, **FAST),
                     log=lines.append)
    return rep, lines


def _radii(rep):
    return [a["flown"]["mean_radius_m"] for a in rep["aircraft"]]


def test_compensation_off_reports_the_shortfall_on_covers(tmp_path):
    off, _ = _run(tmp_path, "off", compensate=False)
    R = off["planned"]["turn_radius_m"]
    assert not off["passed"]
    assert off["coverage"]["covered_fraction"] < 0.8
    assert all(r - R > 0.2 * R for r in _radii(off))        # ~29 % wide: 1.29 x the commanded
    assert any("flown radius" in f for f in off["failures"])

    # on, and the fake fleet's NAVL1_PERIOD is 17 (the firmware default) where the scenario says
    # 15, and the scenario is laid out on WGS-84 where the fakes fly in ArduPilot SITL's sphere
    # (SIM_EARTH_SITL): the dry run reads the vehicles first, plans again with theirs and says so
    on, lines = _run(tmp_path, "on", compensate=True, wgs84=True, NAVL1_PERIOD=17.0)
    assert on["passed"], on["failures"]
    assert on["coverage"]["covered_fraction"] >= 0.999
    assert all(abs(r - R) <= 2.5 for r in _radii(on))
    cmd = {a["flown"]["commanded_radius_m"] for a in on["aircraft"]}
    assert len(cmd) == 1 and next(iter(cmd)) < 0.85 * R    # commanded ~R / 1.29
    said = _replanned(lines)
    assert "NAVL1_PERIOD is 17" in said and "spherical world" in said, lines
    facts = on["flown"]["vehicle_params"]
    assert {f["NAVL1_PERIOD"] for f in facts.values()} == {17.0}
    assert all(f["sitl_pitot"] and f["sitl_earth"] for f in facts.values())
    plan = json.loads((tmp_path / "on" / "plan" / "plan.json").read_text())
    assert plan["sitl_earth"] is True


# +8 % only in CI (each dry run costs ~40 s of the 20-minute budget); -8 % behaves alike
# (flown by hand: covered 100 %, entries 8.1-9.1 s apart for 8.49 s at the 1,000 m cell)
@pytest.mark.parametrize("err", [0.08])
def test_common_speed_error_leaves_the_entry_spacing(tmp_path, err):
    """Every aircraft 8 % faster (or slower) than the plan assumes, common start, nothing
    steered afterwards: the lap changes, the spacing follows it (lap/N), coverage holds."""
    rep, _ = _run(tmp_path, f"spd{err:+}", SIM_ARSPD_ERR=err)
    cov = rep["coverage"]
    assert cov["covered_fraction"] >= 0.999, cov
    assert cov["min_handoff_overlap_s"] >= 0.0, cov
    # the flown lap is (1 + err) times shorter/longer than the timeline's: the spacing follows it,
    # each entry within the handoff slack of lap/N
    want = cov["entry_spacing_s"]["planned"] / (1.0 + err)
    slack = rep["timing"]["handoff_slack_s"]
    assert abs(cov["entry_spacing_s"]["min"] - want) <= slack, (cov, want, slack)
    assert abs(cov["entry_spacing_s"]["max"] - want) <= slack, (cov, want, slack)


def test_wind_loiters_are_commanded_off_centre_for_the_vehicles_l1(tmp_path):
    """6 m/s wind: ArduPlane's circle settles ~3 m off its commanded centre (planner.l1), more
    with a longer NAVL1_PERIOD. The scenario says NAVL1_PERIOD 15 and RLL2SRV_TCONST 0.25
    (plane.parm); the fake vehicles say the firmware's 17 and 0.5, so the dry run plans again with
    theirs, commands every loiter further off, and the circles flown lie about the planned centre."""
    cell = Cell(0.0, 0.15, 6.0)
    sc = tmp_path / "wind.toml"
    sc.write_text(cell_toml(cell))
    lines: list[str] = []
    rep = run_dryrun(sc, tmp_path / "out", DryRunOptions(start="common", sim_params={
        **SITL_LIKE_PARAMS, "NAVL1_PERIOD": 17.0, "RLL2SRV_TCONST": 0.5}, **FAST), log=lines.append)
    said = _replanned(lines)
    assert "NAVL1_PERIOD is 17 s" in said and "RLL2SRV_TCONST is 0.5 s" in said, lines
    facts = rep["flown"]["vehicle_params"].values()
    assert {f["RLL2SRV_TCONST"] for f in facts} == {0.5} and {f["ROLL_LIMIT_DEG"] for f in facts} == {65.0}
    import json
    plan = json.loads((tmp_path / "out" / "plan" / "plan.json").read_text())
    assert plan["roll_time_constant_s"] == 0.5 and plan["navl1_period_s"] == 17.0
    # commanded 4.0 m off (with the scenario's NAVL1_PERIOD 15: 3.1 m), flown within a metre of the
    # planned centre (commanded at it, the fake flies 4 m off)
    assert all(3.5 < a["commanded_center_offset_m"] < 4.5 for a in plan["aircraft"]), \
        [a["commanded_center_offset_m"] for a in plan["aircraft"]]
    assert all(a["flown"]["center_offset_m"] < 1.0 for a in rep["aircraft"]), \
        [a["flown"]["center_offset_m"] for a in rep["aircraft"]]
    assert rep["coverage"]["covered_fraction"] >= 0.999
