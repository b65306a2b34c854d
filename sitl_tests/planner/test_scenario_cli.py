"""Scenario validation and `convoy-mav plan`: every bad value is one line naming the key, exit 2."""

from __future__ import annotations

import copy
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from convoy_mav import geo
from convoy_mav.cli import main
from convoy_mav.errors import ScenarioError
from convoy_mav.planner.loiter import eas2tas_isa
from convoy_mav.plan import make_plan
from convoy_mav.planner import fleet_size, footprint_radius_m, turn_radius_m
from convoy_mav.scenario import load_scenario, parse_scenario

MISSIONS = Path(__file__).resolve().parents[2] / "missions"

BASE = {
    "name": "t",
    "convoy": {"lat_deg": -35.35, "lon_deg": 149.17, "ground_alt_m": 584.0},
    "launch": {"lat_deg": -35.36, "lon_deg": 149.16, "alt_amsl_m": 584.0},
    "sensor": {"fov_deg": 80.0},
    "aircraft": {"count": 5, "airspeed_mps": 22.0, "max_bank_deg": 35.0, "altitude_m": 100.0,
                 "autopilot": "ardupilot", "tracking_margin_m": 30.0},
    "wind": {"speed_mps": 0.0, "from_deg": 0.0},
    "plan": {"layout": "shared", "direction": "ccw", "min_separation_m": 50.0, "handoff_margin_s": 0.5},
}


def _value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return repr(v)


def to_toml(data: dict) -> str:
    top = [f"{k} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    tables = []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append(f"[{k}]\n" + "\n".join(f"{kk} = {_value(vv)}" for kk, vv in v.items()))
    return "\n".join(top) + "\n\n" + "\n\n".join(tables) + "\n"


def _variant(**changes) -> dict:
    """BASE with changes: key 'sec__key' = value sets, = DELETE removes; 'sec' = value replaces."""
    d = copy.deepcopy(BASE)
    for k, v in changes.items():
        if "__" in k:
            sec, key = k.split("__")
            if v is DELETE:
                del d[sec][key]
            else:
                d[sec][key] = v
        elif v is DELETE:
            del d[k]
        else:
            d[k] = v
    return d


DELETE = object()


def _run_cli(tmp_path, text: str, *extra):
    p = tmp_path / "s.toml"
    p.write_text(text, encoding="utf-8")
    return main(["plan", str(p), *extra])


BAD = [
    # (changes, dotted key, words expected in the message)
    (dict(convoy=DELETE), "convoy", "missing section"),
    (dict(sensor=DELETE), "sensor", "missing section"),
    (dict(aircraft=DELETE), "aircraft", "missing section"),
    (dict(extra=1), "extra", "unknown key"),
    (dict(convoy__latitude=1.0), "convoy.latitude", "unknown key"),
    (dict(convoy__lat_deg=91.0), "convoy.lat_deg", "out of range"),
    (dict(convoy__lat_deg=-90.5), "convoy.lat_deg", "out of range"),
    (dict(convoy__lon_deg=181.0), "convoy.lon_deg", "out of range"),
    (dict(convoy__lat_deg="north"), "convoy.lat_deg", "expected a number"),
    (dict(convoy__lat_deg=DELETE), "convoy.lat_deg", "missing"),
    (dict(convoy__ground_alt_m=20000.0), "convoy.ground_alt_m", "out of range"),
    (dict(convoy=5), "convoy", "expected a table"),
    (dict(launch__lat_deg=95.0), "launch.lat_deg", "out of range"),
    (dict(launch__lon_deg=DELETE), "launch.lon_deg", "missing"),
    (dict(launch__alt_amsl_m=True), "launch.alt_amsl_m", "expected a number"),
    (dict(launch__alt_amsl_m=800.0), "aircraft.altitude_m", "launch point"),
    (dict(sensor__fov_deg=DELETE), "sensor.radius_m", "missing"),
    (dict(sensor__fov_deg=180.0), "sensor.fov_deg", "out of range"),
    (dict(sensor__radius_m=80.0), "sensor.fov_deg", "not both"),
    (dict(sensor={"radius_m": -5.0}), "sensor.radius_m", "out of range"),
    (dict(sensor={"radius_m": 0.0}), "sensor.radius_m", "out of range"),
    (dict(aircraft__count=0), "aircraft.count", "out of range"),
    (dict(aircraft__count=2.5), "aircraft.count", "expected an integer"),
    (dict(aircraft__count="3"), "aircraft.count", "expected an integer"),
    (dict(aircraft__airspeed_mps=0.0), "aircraft.airspeed_mps", "out of range"),
    (dict(aircraft__airspeed_mps=DELETE), "aircraft.airspeed_mps", "missing"),
    (dict(aircraft__max_bank_deg=90.0), "aircraft.max_bank_deg", "out of range"),
    (dict(aircraft__max_bank_deg=95.0), "aircraft.max_bank_deg", "out of range"),
    (dict(aircraft__max_bank_deg=0.0), "aircraft.max_bank_deg", "out of range"),
    (dict(aircraft__max_bank_deg=DELETE), "aircraft.max_bank_deg", "turn_radius_m"),
    (dict(aircraft__turn_radius_m=-100.0), "aircraft.turn_radius_m", "out of range"),
    (dict(aircraft__turn_radius_m=50.0), "aircraft.turn_radius_m", "below"),
    (dict(aircraft__altitude_m=-10.0), "aircraft.altitude_m", "out of range"),
    (dict(aircraft__autopilot="inav"), "aircraft.autopilot", "ardupilot"),
    (dict(aircraft__sysids=[1, 2, 3]), "aircraft.sysids", "one per aircraft"),
    (dict(aircraft__sysids=[1, 2, 3, 3, 4]), "aircraft.sysids", "appears twice"),
    (dict(aircraft__sysids=[1, 2, 3, 4, 300]), "aircraft.sysids[4]", "1..255"),
    (dict(aircraft__sysids=7), "aircraft.sysids", "expected an array"),
    (dict(aircraft__tracking_margin_m=-1.0), "aircraft.tracking_margin_m", "out of range"),
    (dict(aircraft__min_airspeed_mps=25.0), "aircraft.min_airspeed_mps", "above airspeed_mps"),
    (dict(aircraft__max_airspeed_mps=20.0), "aircraft.max_airspeed_mps", "below airspeed_mps"),
    (dict(aircraft__takeoff="yes"), "aircraft.takeoff", "true or false"),
    (dict(wind__speed_mps=22.0), "wind.speed_mps", "not below"),
    (dict(wind__speed_mps=-1.0), "wind.speed_mps", "out of range"),
    (dict(wind__from_deg=360.0), "wind.from_deg", "out of range"),
    (dict(wind={"speed_mps": 5.0}), "wind.from_deg", "missing"),
    (dict(wind__gust_mps=3.0), "wind.gust_mps", "unknown key"),
    (dict(plan__layout="ring"), "plan.layout", '"shared" | "rotated"'),
    (dict(plan__direction="left"), "plan.direction", '"cw" | "ccw"'),
    (dict(plan__min_separation_m=-5.0), "plan.min_separation_m", "out of range"),
    (dict(plan__handoff_margin_s=-0.1), "plan.handoff_margin_s", "out of range"),
    (dict(plan__handoff_margin_s=60.0), "plan.handoff_margin_s", "shorter than the dwell"),
    (dict(plan__layer_spacing_m="30"), "plan.layer_spacing_m", "expected a number"),
    (dict(plan__center_bearing_deg=400.0), "plan.center_bearing_deg", "out of range"),
    (dict(plan__flown_radius_error_m=[5.0, 10.0]), "plan.flown_radius_error_m", "min_m <= 0 <= max_m"),
    (dict(plan__flown_radius_error_m=[0.0]), "plan.flown_radius_error_m", "two numbers"),
    (dict(plan__flown_radius_error_m=[-90.0, 5.0]), "plan.flown_radius_error_m", "beyond -R/2"),
    (dict(name=3), "name", "expected a string"),
]


@pytest.mark.parametrize("changes, key, words", BAD, ids=[b[1] + ":" + b[2] for b in BAD])
def test_every_bad_value_is_one_line_naming_the_key(tmp_path, capsys, changes, key, words):
    rc = _run_cli(tmp_path, to_toml(_variant(**changes)))
    out, err = capsys.readouterr()
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"convoy-mav plan: error: {key}: "), lines[0]
    assert words in lines[0]
    assert "Traceback" not in err


def test_parse_scenario_raises_scenario_error_with_the_field():
    with pytest.raises(ScenarioError) as exc:
        parse_scenario(_variant(convoy__lat_deg=123.0))
    assert exc.value.field == "convoy.lat_deg"
    assert "123" in str(exc.value)


@pytest.mark.parametrize("text, words", [
    ("[convoy\nlat_deg = 1", "not valid TOML"),
    ("[convoy]\nlat_deg = = 1\n", "not valid TOML"),
    ("[convoy]\nlat_deg = 1\n[convoy]\nlon_deg = 2\n", "not valid TOML"),
])
def test_bad_toml_syntax_is_one_line(tmp_path, capsys, text, words):
    assert _run_cli(tmp_path, text) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("convoy-mav plan: error: scenario: ") and words in err[0]


def test_missing_file_directory_and_binary(tmp_path, capsys):
    assert main(["plan", str(tmp_path / "nope.toml")]) == 2
    assert "file not found" in capsys.readouterr().err
    assert main(["plan", str(tmp_path)]) == 2
    assert "directory" in capsys.readouterr().err
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe\x00[convoy]")
    assert main(["plan", str(tmp_path / "bin.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "UTF-8" in err[0]


def test_impossible_margin_is_a_plan_error(tmp_path, capsys):
    # slack -> dwell as N grows; a margin of 99% of the dwell needs more than 64 aircraft
    sc = parse_scenario(_variant(plan__handoff_margin_s=0.1))
    dwell = make_plan(sc).dwell_s
    rc = _run_cli(tmp_path, to_toml(_variant(plan__handoff_margin_s=0.99 * dwell)))
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "no fleet of up to 64" in err[0]


# --- good scenarios -----------------------------------------------------------------------------
def test_default_scenario_plan(capsys):
    rc = main(["plan", str(MISSIONS / "default.toml")])
    out, err = capsys.readouterr()
    assert rc == 0
    sc = load_scenario(MISSIONS / "default.toml")
    plan = make_plan(sc)
    # sized for max_airspeed 24 m/s flown as TRUE airspeed at the circle altitude (ISA)
    k = eas2tas_isa(sc.convoy.ground_alt_m + sc.aircraft.altitude_m)
    R = turn_radius_m(24.0 * k, 35.0) + 30.0
    r = footprint_radius_m(100.0, 80.0)
    assert plan.turn_radius_m == pytest.approx(R) and plan.sensor_radius_m == pytest.approx(r)
    assert 3 <= plan.n_required <= 6 and plan.n_aircraft == plan.n_required
    assert plan.n_required >= fleet_size(r, R)
    assert plan.covered_fraction == 1.0 and plan.handoff_slack_s >= 0.5
    assert plan.radius_error_max_m >= 18.0        # sized for ArduPlane's wide loiters
    launch_km = geo.distance_m(plan.launch_lat_deg, plan.launch_lon_deg, plan.convoy_lat_deg, plan.convoy_lon_deg) / 1000
    assert 1.0 <= launch_km <= 2.0
    for a in plan.aircraft:
        assert f"{a.center_lat_deg:.7f}" in out and f"{a.entry_offset_s:.2f}" in out
    assert f"N = {plan.n_required} required" in out
    assert "warning" not in err


def test_geodetic_round_trip_of_the_plan():
    plan = make_plan(load_scenario(MISSIONS / "windy.toml"))
    for a in plan.aircraft:
        e, n, _ = geo.geodetic2enu(a.center_lat_deg, a.center_lon_deg, plan.convoy_alt_amsl_m,
                                   plan.convoy_lat_deg, plan.convoy_lon_deg, plan.convoy_alt_amsl_m)
        assert (e, n) == (pytest.approx(a.center_e_m, abs=1e-3), pytest.approx(a.center_n_m, abs=1e-3))
        e, n, _ = geo.geodetic2enu(a.entry_lat_deg, a.entry_lon_deg, plan.convoy_alt_amsl_m,
                                   plan.convoy_lat_deg, plan.convoy_lon_deg, plan.convoy_alt_amsl_m)
        assert math.hypot(e, n) == pytest.approx(plan.sensor_radius_m, abs=1e-3)
        # the geodesic distance convoy -> circle centre is d = sqrt(R^2 - r^2), measured on the
        # ellipsoid: the plan's ENU plane sits at the convoy's ground, 584 m up, so scale by
        # Re / (Re + h) (about 1e-4 here)
        d = geo.distance_m(plan.convoy_lat_deg, plan.convoy_lon_deg, a.center_lat_deg, a.center_lon_deg)
        scale = 6371000.0 / (6371000.0 + plan.convoy_alt_amsl_m)
        assert d == pytest.approx(math.sqrt(plan.turn_radius_m ** 2 - plan.sensor_radius_m ** 2) * scale, abs=2e-3)
    # compass heading at entry matches the ENU ground track
    a = plan.aircraft[0]
    th = math.atan2(a.entry_e_m - a.center_e_m, -(a.entry_n_m - a.center_n_m))  # CCW tangent
    assert a.entry_heading_deg == pytest.approx((90 - math.degrees(th)) % 360, abs=1e-6)


def test_too_few_aircraft_warn_with_the_coverage(tmp_path, capsys):
    rc = _run_cli(tmp_path, to_toml(_variant(aircraft__count=2)))
    out, err = capsys.readouterr()
    assert rc == 0
    plan = make_plan(parse_scenario(_variant(aircraft__count=2)))
    assert plan.covered_fraction < 1 and plan.gap_s > 0
    warn = [l for l in err.splitlines() if "too few aircraft" in l]
    assert len(warn) == 1 and f"{100 * plan.covered_fraction:.1f}%" in warn[0]
    assert f"{plan.gap_s:.1f} s" in warn[0]


def test_json_output_is_one_object(tmp_path, capsys):
    assert main(["plan", str(MISSIONS / "wide_sensor.toml"), "--json"]) == 0
    out = capsys.readouterr().out
    d = json.loads(out)
    assert d["n_required"] == 1 and d["n_aircraft"] == 1
    assert d["handoff_slack_s"] is None and d["dwell_s"] is None      # infinite: one circle covers
    assert d["aircraft"][0]["center_e_m"] == 0.0
    assert d["scenario"]["sensor"]["radius_m"] == 200.0
    assert d["scenario_source"].endswith("wide_sensor.toml")


@pytest.mark.parametrize("name", ["default", "windy", "wide_sensor", "px4"])
def test_bundled_scenarios_plan_cleanly(name):
    plan = make_plan(load_scenario(MISSIONS / f"{name}.toml"))
    assert plan.covered_fraction == 1.0 and plan.handoff_slack_s >= 0
    assert len(plan.aircraft) == plan.n_aircraft >= plan.n_required
    assert len({a.sysid for a in plan.aircraft}) == plan.n_aircraft
    assert all(a.radius_m >= plan.min_turn_radius_m - 1e-9 for a in plan.aircraft)
    json.dumps(plan.to_dict(), allow_nan=False)


def test_px4_scenario_keeps_its_autopilot_and_sysids():
    plan = make_plan(load_scenario(MISSIONS / "px4.toml"))
    assert {a.autopilot for a in plan.aircraft} == {"px4"}
    assert [a.sysid for a in plan.aircraft] == [1, 2, 3, 4]
    assert {a.direction for a in plan.aircraft} == {"cw"}


def test_rotated_layout_puts_aircraft_on_layers():
    plan = make_plan(parse_scenario(_variant(plan__layout="rotated", plan__layer_spacing_m=20.0)))
    alts = sorted(a.altitude_m for a in plan.aircraft)
    assert alts == pytest.approx([100.0 + 20.0 * i for i in range(plan.n_aircraft)])
    assert len({(round(a.center_e_m, 3), round(a.center_n_m, 3)) for a in plan.aircraft}) == plan.n_aircraft


def test_console_script_runs_as_a_real_process(tmp_path):
    exe = shutil.which("convoy-mav", path=os.path.dirname(sys.executable)) or shutil.which("convoy-mav")
    cmd = [exe] if exe else [sys.executable, "-m", "convoy_mav"]
    ok = subprocess.run([*cmd, "plan", str(MISSIONS / "default.toml"), "--json"],
                        capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["n_aircraft"] == make_plan(load_scenario(MISSIONS / "default.toml")).n_aircraft
    bad = tmp_path / "bad.toml"
    bad.write_text(to_toml(_variant(aircraft__max_bank_deg=90.0)))
    res = subprocess.run([*cmd, "plan", str(bad)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [res.stderr.strip()]
    assert res.stderr.startswith("convoy-mav plan: error: aircraft.max_bank_deg: 90 is out of range")
    helped = subprocess.run([*cmd, "plan", "--help"], capture_output=True, text=True, timeout=60)
    assert helped.returncode == 0 and "--json" in helped.stdout and "--out" in helped.stdout


def test_out_writes_the_plan_directory(tmp_path, capsys):
    out = tmp_path / "plan_out"
    assert main(["plan", str(MISSIONS / "px4.toml"), "--out", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    doc = json.loads((out / "plan.json").read_text())
    plan = make_plan(load_scenario(MISSIONS / "px4.toml"))
    assert len(doc["aircraft"]) == plan.n_aircraft
    assert all((out / f"{a.name}.waypoints").is_file() for a in plan.aircraft)


def test_plan_out_survives_a_reader_that_stops_early(tmp_path, default_common):
    """`convoy-mav plan ... --out DIR | head -2`: no traceback, and DIR is written anyway.
    (The default launched all at T0: its crew launch's build takes minutes on a loaded machine,
    and is not what this test is about.)"""
    import subprocess
    import sys

    out = tmp_path / "p"
    proc = subprocess.Popen([sys.executable, "-m", "convoy_mav", "plan", str(default_common),
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()       # the reader goes away before the plan is printed, as `head` may
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "Traceback" not in err
    assert proc.returncode in (0, 141)
    assert (out / "plan.json").is_file() and (out / "uav1.waypoints").is_file()
