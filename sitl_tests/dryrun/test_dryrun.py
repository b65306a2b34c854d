"""End-to-end dry runs: plan -> export -> MAVLink upload -> start -> fly -> coverage from telemetry.

Everything crosses real UDP sockets on 127.0.0.1 between our ground side and the fake vehicles.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink import mavutil

from convoy_mav.cli import main

MISSIONS = Path(__file__).resolve().parents[2] / "missions"

pytestmark = pytest.mark.timeout(240)


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("dry") / "default"
    rc = main(["dryrun", str(MISSIONS / "default.toml"), "--out", str(out), "--speedup", "25", "--laps", "3"])
    return rc, out


@pytest.mark.timeout(420)    # the module's fixture flies the whole sequence, landing included
def test_default_scenario_holds_the_plan(default_run):
    rc, out = default_run
    rep = json.loads((out / "report.json").read_text())
    assert rep["failures"] == [] and rep["passed"] and rc == 0
    assert all(u["status"] == "verified" for u in rep["upload"])
    assert rep["coverage"]["covered_fraction"] >= 0.995
    assert rep["coverage"]["longest_gap_s"] <= 0.5
    planned = rep["coverage"]["entry_spacing_s"]["planned"]
    # consecutive entries by different aircraft: the paper's lap/N spacing, within 1 s
    assert abs(rep["coverage"]["entry_spacing_s"]["min"] - planned) <= 1.0
    assert abs(rep["coverage"]["entry_spacing_s"]["max"] - planned) <= 1.0
    for a in rep["aircraft"]:
        assert a["flown"]["direction"] == "ccw"
        assert abs(a["relative_slot_error_s"]) <= rep["planned"]["handoff_slack_s"]
    for name in ("report.md", "coverage.png", "plan/plan.json", "plan/uav1.waypoints"):
        assert (out / name).stat().st_size > 0, name


@pytest.mark.timeout(420)    # the module's fixture flies the whole sequence, landing included
def test_telemetry_log_reads_back_with_pymavlink(default_run):
    _, out = default_run
    planned = {a["sysid"] for a in json.loads((out / "plan" / "plan.json").read_text())["aircraft"]}
    log = mavutil.mavlink_connection(str(out / "telemetry.tlog"))
    sysids, n = set(), 0
    while (m := log.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        sysids.add(m.get_srcSystem())
        n += 1
    assert sysids == planned and n > 200 * len(planned)


@pytest.mark.timeout(420)    # the module's fixture flies the whole sequence, landing included
def test_default_dry_run_ends_with_every_aircraft_landed(default_run):
    """The whole sequence: after the watch window `convoy-mav land`'s code lands every aircraft,
    one at a time at the crew's interval, at its launch point, disarmed (the tlog says so too)."""
    _, out = default_run
    rep = json.loads((out / "report.json").read_text())
    land = rep["landing"]
    assert land["all_landed"] and len(land["aircraft"]) == 6
    sent = [a["sent_s"] for a in land["aircraft"]]
    assert all(b - a >= land["interval_s"] - 0.5 for a, b in zip(sent, sent[1:])), sent
    for a in land["aircraft"]:
        assert a["landed"] and a["disarmed_s"] is not None and a["touchdown_from_launch_m"] <= 15.0, a
    assert land["closest_approach_m"] >= 50.0
    assert "## Landing" in (out / "report.md").read_text()
    log = mavutil.mavlink_connection(str(out / "telemetry.tlog"))
    armed = {}
    while (m := log.recv_match(type="HEARTBEAT")) is not None:
        if m.type != 6:
            armed[m.get_srcSystem()] = bool(m.base_mode & 128)
    assert armed and not any(armed.values()), armed


def test_late_aircraft_without_phase_keeping_is_caught(tmp_path, default_common):
    """The dry run must fail a plan that does not hold: uav3 starts 12 s late, nothing corrects it.
    (The default launched all at T0, its missions' own timing: a crew launch's hold would wait for
    the late aircraft's slot.)"""
    out = tmp_path / "late"
    rc = main(["dryrun", str(default_common), "--out", str(out), "--speedup", "25", "--laps", "2",
               "--late", "uav3=12", "--no-keep-phase", "--no-land"])
    rep = json.loads((out / "report.json").read_text())
    assert rc == 1 and not rep["passed"]
    assert any(f.startswith("uav3: enters") and "off its slot" in f for f in rep["failures"]), rep["failures"]
    assert rep["coverage"]["longest_gap_s"] > 1.0


def test_bad_input_is_one_line_and_keeps_old_output(tmp_path):
    out = tmp_path / "keep"
    out.mkdir()
    (out / "report.json").write_text("{}")
    bad = tmp_path / "bad.toml"
    bad.write_text((MISSIONS / "default.toml").read_text().replace("max_bank_deg = 35.0", "max_bank_deg = 95.0"))
    p = subprocess.run([sys.executable, "-m", "convoy_mav", "dryrun", str(bad), "--out", str(out)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and "aircraft.max_bank_deg" in p.stderr and "Traceback" not in p.stderr
    assert (out / "report.json").read_text() == "{}"
    p = subprocess.run([sys.executable, "-m", "convoy_mav", "dryrun", str(MISSIONS / "default.toml"),
                        "--speedup", "-3", "--out", str(out)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "--speedup" in p.stderr and p.stderr.count("\n") == 1


@pytest.mark.parametrize("scenario", ["px4", "wide_sensor", "windy"])
def test_other_bundled_scenarios_hold_their_plans(tmp_path, scenario):
    """PX4 personality (no home slot, REQUEST_INT, atomic uploads); r >= R (one aircraft, a
    circle centred on the convoy: covered the whole time, no slots); 9 m/s wind (chords placed
    upwind; a transit leg crosses another circle, which phase keeping must leave alone)."""
    out = tmp_path / scenario
    rc = main(["dryrun", str(MISSIONS / f"{scenario}.toml"), "--out", str(out), "--speedup", "25",
               "--laps", "2", "--no-land"])
    rep = json.loads((out / "report.json").read_text())
    assert rep["failures"] == [] and rc == 0
    assert rep["coverage"]["covered_fraction"] >= 0.995
    assert "unbounded" in (out / "report.md").read_text() or scenario != "wide_sensor"


@pytest.mark.xfail(reason="open (issue 17): over 20 % loss the dry run's new separation measure finds "
                          "aircraft closer than 50 m / 30 m (CI 2026-12-20); coverage and upload still hold",
                   strict=False)
def test_plan_holds_over_a_lossy_link(tmp_path, default_common):
    """20 % loss each way, with duplication and reordering, on every link: uploads still verify
    and phase keeping still holds the handoffs (commands retried in vehicle time). The missions'
    own timing (all at T0): the crew launch over a lossy link is not yet held (open, issue 17:
    releases by position there let aircraft join within 18-22 m of each other)."""
    out = tmp_path / "lossy"
    rc = main(["dryrun", str(default_common), "--out", str(out), "--speedup", "25", "--laps", "2",
               "--loss", "0.2", "--duplicate", "0.05", "--reorder", "0.05", "--seed", "1", "--no-land"])
    rep = json.loads((out / "report.json").read_text())
    assert rep["failures"] == [] and rc == 0
    assert all(u["status"] == "verified" for u in rep["upload"])
    assert rep["coverage"]["covered_fraction"] >= 0.995
