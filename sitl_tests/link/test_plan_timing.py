"""start's timing model read from real `convoy-mav plan --out` directories (no network)."""

from __future__ import annotations

import json
import math

from pathlib import Path

import pytest

from convoy_mav.cli import main
from convoy_mav.geo import geodetic2enu
from convoy_mav.control.schedule import Track as _Track, timing_from_plan

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


@pytest.mark.parametrize("scenario", ["default.toml", "windy.toml", "px4.toml"])
def test_phase_model_agrees_with_the_plans_own_timeline(tmp_path, scenario, capsys):
    out = tmp_path / "plan"
    assert main(["plan", str(MISSIONS / scenario), "--out", str(out)]) == 0
    capsys.readouterr()
    plan = json.loads((out / "plan.json").read_text())
    ft = timing_from_plan(plan, {a["name"]: a["sysid"] for a in plan["aircraft"]})
    assert len(ft.aircraft) == len(plan["aircraft"]) and ft.lap_s == plan["lap_s"]
    by_name = {r["name"]: r for r in plan["schedule"]}
    for a, ac in zip(ft.aircraft, plan["aircraft"]):
        assert a.start_s == by_name[a.name]["start_s"]
        track = _Track(a, ft)
        e, n, _ = geodetic2enu(ac["entry_lat_deg"], ac["entry_lon_deg"], 0.0, a.center_lat_deg, a.center_lon_deg, 0.0)
        entry_angle = math.atan2(n, e) % (2 * math.pi)
        # an aircraft at its entry point at each planned entry time is exactly on schedule
        for t in ac["timeline"]["entry_times_s"]:
            assert abs(track.ahead_s(entry_angle, t)) < 0.01
        # a quarter lap further round at the same time is a quarter lap ahead
        quarter = (entry_angle + a.direction * math.pi / 2) % (2 * math.pi)
        assert track.ahead_s(quarter, ac["timeline"]["entry_times_s"][0]) == pytest.approx(
            track.lap_s / 4, rel=0.35)    # wind makes quarters unequal in time
