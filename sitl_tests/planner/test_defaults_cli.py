"""The convoy's ground when the scenario does not give it, through the real CLI: `plan` takes the
launch ground and says so (its text and plan.json's convoy_ground_from); `plan` prints no Python
reprs. (Flying such a scenario on vehicles standing at 584 m: sitl_tests/dryrun/test_defaults_connect.py.)"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from convoy_mav.cli import main

MISSIONS = Path(__file__).resolve().parents[2] / "missions"

SCENARIO = """
name = "noground"
[convoy]
lat_deg = -35.3524466
lon_deg = 149.1751376
{ground}
[launch]
lat_deg = -35.363262
lon_deg = 149.165237
{launch_alt}
[sensor]
radius_m = 200.0
[aircraft]
count = 1
airspeed_mps = 22.0
max_bank_deg = 35.0
tracking_margin_m = 30.0
altitude_m = 120.0
"""


@pytest.mark.parametrize("ground, launch_alt, ground_from, ground_m, launch_m, said", [
    ("", "alt_amsl_m = 584.0", "launch.alt_amsl_m", 584.0, 584.0,
     "(convoy.ground_alt_m not given: the launch ground (launch.alt_amsl_m))"),
    ("", "", "default", 0.0, 0.0,
     "(convoy.ground_alt_m not given: the launch ground; launch.alt_amsl_m not given either: 0 m, "
     "which `dryrun --connect` replaces with the vehicles' home)"),
    ("ground_alt_m = 600.0", "alt_amsl_m = 584.0", "convoy.ground_alt_m", 600.0, 584.0, ""),
])
def test_plan_takes_the_launch_ground_when_the_convoy_ground_is_not_given_and_says_so(
        tmp_path, capsys, ground, launch_alt, ground_from, ground_m, launch_m, said):
    sc = tmp_path / "s.toml"
    sc.write_text(SCENARIO.format(ground=ground, launch_alt=launch_alt))
    assert main(["plan", str(sc), "--out", str(tmp_path / "p")]) == 0
    out = capsys.readouterr().out.splitlines()
    convoy = [ln for ln in out if ln.startswith("convoy ")]
    assert len(convoy) == 1 and f"ground {ground_m:.1f} m AMSL" in convoy[0], out
    assert convoy[0].endswith(said) if said else "not given" not in convoy[0], convoy
    doc = json.loads((tmp_path / "p" / "plan.json").read_text())
    assert doc["convoy_ground_from"] == ground_from
    assert doc["convoy_alt_amsl_m"] == ground_m and doc["launch_alt_amsl_m"] == launch_m
    # 120 m above the convoy's ground, relative to the launch point
    assert doc["aircraft"][0]["altitude_m"] == pytest.approx(ground_m + 120.0 - launch_m)
    assert main(["plan", str(sc), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["convoy_ground_from"] == ground_from


def test_a_ground_given_below_the_launch_is_still_refused_naming_both_altitudes(tmp_path, capsys):
    sc = tmp_path / "s.toml"
    sc.write_text(SCENARIO.format(ground="ground_alt_m = 0.0", launch_alt="alt_amsl_m = 584.0"))
    assert main(["plan", str(sc)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["convoy-mav plan: error: aircraft.altitude_m: 120 m above the convoy's ground (0.0 m AMSL, "
                   "convoy.ground_alt_m) puts the aircraft -464.0 m relative to the launch point (584.0 m AMSL); "
                   "expected above it"], err


RAW = [re.compile(p) for p in (r"\{'", r"': ", r"\(\d+\.\d+, ", r"\[-?\d+\.\d+, ", r"\bNone\b", r"\d\.\d{8,}")]


@pytest.mark.parametrize("scenario", ["default", "windy", "px4", "wide_sensor"])
def test_plan_text_has_no_python_reprs_or_unrounded_figures(tmp_path, capsys, scenario):
    assert main(["plan", str(MISSIONS / f"{scenario}.toml"), "--out", str(tmp_path / "p")]) == 0
    cap = capsys.readouterr()
    for text in (cap.out, cap.err):
        for pat in RAW:
            assert not pat.search(text), (pat.pattern, pat.search(text), text)


def test_a_flown_radius_range_is_written_as_the_scenario_writes_it(tmp_path, capsys):
    """Too few aircraft for plan.flown_radius_error_m: the warning quotes [0, 18], not a Python list of floats."""
    text = (MISSIONS / "default.toml").read_text().replace("count = 6", "count = 5")
    sc = tmp_path / "five.toml"
    sc.write_text(text)
    assert main(["plan", str(sc)]) == 0
    err = capsys.readouterr().err
    assert "plan.flown_radius_error_m = [0, 18] may not be met" in err, err
