"""Separation measured from telemetry (dryrun.separation): a recorded ArduPlane SITL flight read
back to the metre, dry runs on fake vehicles (real UDP on 127.0.0.1) reporting the closest
approach per phase, and one whose plan puts two aircraft on one slot, FAILed naming them."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from convoy_mav.cli import main
from convoy_mav.dryrun import separation as ds
from convoy_mav.formats.tlog import read_tlog
from convoy_mav.geo import distance_m, earth_of

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
FLIGHT = Path(__file__).resolve().parents[1] / "data" / "arduplane" / "default-common"


def _fixture_flown():
    """The SITL flight's tracks on each vehicle's own clock since T0, as its report had them."""
    plan = json.loads((FLIGHT / "plan.json").read_text())
    tb = json.loads((FLIGHT / "report.json").read_text())["time_base"]
    tracks = read_tlog(FLIGHT / "telemetry.tlog")
    flown, raw = {}, {}
    for a in plan["aircraft"]:
        tr = tracks[a["sysid"]]
        off = tb["tlog_epoch_s"] + tb["t0_vehicle_s"][a["name"]]
        e, n = tr.enu_m(plan["convoy_lat_deg"], plan["convoy_lon_deg"], earth=earth_of(plan))
        flown[a["name"]] = ds.flown_track(a["name"], tr, off, e, n)
        raw[a["name"]] = (tr, off)
    return plan, flown, raw


def test_sitl_flight_separation_per_phase_read_from_its_telemetry():
    """default-common (six ArduPlane SITL, one launch point, all at T0, a plan from before the
    shared departure: launch area 328 m). Checked by hand from the raw 5 Hz samples: uav3 and
    uav6 climb out 18 deg apart and are 44.6 m apart (geodesic), 7 m vertically, at 15.4 s,
    when both have just left the 328 m launch area: below 50 m, a real finding."""
    plan, flown, raw = _fixture_flown()
    assert ds.rules(plan) == (50.0, 30.0, pytest.approx(327.77, abs=0.01))    # as its warning says: 328 m
    check, sources = ds.measure(plan, flown)
    assert set(sources.values()) == {"MISSION_CURRENT"}      # the recorder keeps MISSION_CURRENT
    b = check.by_phase
    assert b["takeoff"] is None                                # all of it within the launch area
    climb = b["climb"]
    assert set(climb.pair) == {"uav3", "uav6"} and climb.phases == ("climb", "climb")
    assert climb.t_s == pytest.approx(15.4, abs=0.3)
    assert climb.horizontal_m == pytest.approx(44.4, abs=1.0) and climb.vertical_m == pytest.approx(7.2, abs=0.5)
    assert not climb.separated and check.closest == climb and not check.separated
    assert set(b["hold"].pair) == {"uav1", "uav2"} and b["hold"].horizontal_m == pytest.approx(261.3, abs=2.0)
    assert set(b["release"].pair) == {"uav4", "uav5"} and b["release"].horizontal_m == pytest.approx(120.4, abs=1.5)
    assert set(b["join"].pair) == {"uav4", "uav5"} and b["join"].horizontal_m == pytest.approx(114.6, abs=1.5)
    # six on a 129.9 m flown circle: 129.9 m apart if on their slots; uav6 flew 0.9 s late of its
    # slot (the report's relative slot error), closing on uav1 behind it
    assert set(b["circle"].pair) == {"uav1", "uav6"} and b["circle"].horizontal_m == pytest.approx(116.6, abs=1.5)
    assert all(b[p].vertical_m < 1.0 for p in ("release", "join", "circle"))      # one layer
    # the reader against the raw samples nearest 15.45 s on each clock (no interpolation)
    (t3, o3), (t6, o6) = raw["uav3"], raw["uav6"]
    i = int(np.argmin(abs(t3.time_s - o3 - climb.t_s)))
    j = int(np.argmin(abs(t6.time_s - o6 - climb.t_s)))
    by_hand = distance_m(t3.lat_deg[i], t3.lon_deg[i], t6.lat_deg[j], t6.lon_deg[j])
    assert by_hand == pytest.approx(climb.horizontal_m, abs=1.5)
    assert abs(t3.alt_amsl_m[i] - t6.alt_amsl_m[j]) == pytest.approx(climb.vertical_m, abs=0.5)
    fails = ds.failures(check)
    assert len(fails) == 1 and "uav3 (climb) and uav6 (climb) at t = 15.4 s" in fails[0] and "climb phase" in fails[0]


def test_without_mission_current_the_phases_come_from_the_timeline_windows():
    plan, flown, _raw = _fixture_flown()
    bare = {n: replace(f, current_t_s=np.empty(0), current_seq=np.empty(0, dtype=int)) for n, f in flown.items()}
    check, sources = ds.measure(plan, bare)
    assert set(sources.values()) == {"timeline"}
    climb = check.by_phase["climb"]           # 15.4 s lies in every aircraft's climb window (6.1-35 s)
    assert set(climb.pair) == {"uav3", "uav6"} and climb.horizontal_m == pytest.approx(44.4, abs=1.0)


def test_launch_area_follows_the_crew_interval_and_airborne_means_off_the_ground():
    plan, flown, _raw = _fixture_flown()
    crew = dict(plan, crew={"interval_s": 30.0})            # a crew launching one at a time: judged everywhere
    assert ds.rules(crew)[2] == 0.0
    everywhere, _ = ds.measure(crew, flown)
    # everyone left one point at T0: within seconds of the take-off two aircraft were metres apart
    c = everywhere.by_phase["takeoff"]
    assert c is not None and c.horizontal_m < 5.0 and c.t_s < 10.0
    assert min(ds.airborne(f.relative_alt_m, f.groundspeed_mps)[0] for f in flown.values()) == 0   # on the ground at first
    stated = dict(plan, separation={"min_horizontal_m": 50.0, "min_vertical_m": 30.0, "not_judged_within_m": 400.0})
    assert ds.rules(stated) == (50.0, 30.0, 400.0)


def test_airborne_holds_through_a_low_fast_landing_and_not_a_roll():
    alt = np.array([0.0, 0.0, 3.0, 8.0, 30.0, 4.0, 1.0, 0.2])
    gs = np.array([0.0, 15.0, 20.0, 22.0, 22.0, 18.0, 12.0, 2.0])
    assert ds.airborne(alt, gs).tolist() == [False, False, False, True, True, True, True, False]


def test_fake_fleet_dry_run_reports_separation_per_phase(tmp_path, default_common):
    # the default launched all at T0: its holds left on the plan's clock, so the fake flies the
    # plan's timeline (a crew launch's holds are released by position, passes off that timeline).
    # At 10x: a clock release sent 0.1 s of wall late under a full CI host is 1 vehicle s, not
    # 2.5 (at 25x one joined 21 m off the plan's closest approach, CI 2026-12-20)
    out = tmp_path / "default"
    rc = main(["dryrun", str(default_common), "--out", str(out), "--speedup", "10", "--laps", "1",
               "--settle-laps", "0", "--no-land"])
    rep = json.loads((out / "report.json").read_text())
    plan = json.loads((out / "plan" / "plan.json").read_text())
    s = rep["separation"]
    assert rc == 0 and rep["passed"] and s["separated"], rep["failures"]
    assert s["source"] == "telemetry" and set(s["phase_from"].values()) == {"MISSION_CURRENT"}
    assert (s["min_horizontal_m"], s["min_vertical_m"]) == (50.0, 30.0)
    assert s["not_judged_within_m"] == plan["separation"]["not_judged_within_m"]
    flown_phases = {p for p, a in s["by_phase"].items() if a is not None}
    assert {"transit", "hold", "release", "join", "circle"} <= flown_phases
    # the fake flies the plan's timeline: each phase's closest approach within 10 m of the plan's
    for p in flown_phases & {k for k, v in plan["separation"]["by_phase"].items() if v}:
        a, b = s["by_phase"][p], plan["separation"]["by_phase"][p]
        assert abs(a["horizontal_m"] - b["horizontal_m"]) <= 10.0, (p, a, b)
        assert abs(a["vertical_m"] - b["vertical_m"]) <= 10.0, (p, a, b)
    md = (out / "report.md").read_text()
    assert "## Separation" in md and "| phase | closest pair | time s |" in md
    assert "| circle |" in md and "not judged within" in md


def _same_slot(plan_dir: Path, twin: str, of: str) -> None:
    """Give aircraft `twin` the mission, timeline and schedule of aircraft `of`: one circle,
    one phase, both launched from the one launch point at T0."""
    doc = json.loads((plan_dir / "plan.json").read_text())
    by = {a["name"]: a for a in doc["aircraft"]}
    src, dst = by[of], by[twin]
    for k, v in src.items():
        if k not in ("name", "sysid", "index", "files"):
            dst[k] = v
    sched = {s["name"]: s for s in doc["schedule"]}
    sched[twin].update({k: v for k, v in sched[of].items() if k != "name"})
    (plan_dir / "plan.json").write_text(json.dumps(doc, indent=2))
    shutil.copyfile(plan_dir / src["files"]["waypoints"], plan_dir / dst["files"]["waypoints"])
    shutil.copyfile(plan_dir / src["files"]["qgc_plan"], plan_dir / dst["files"]["qgc_plan"])


def test_two_aircraft_on_one_slot_fail_naming_the_pair_time_and_phase(tmp_path):
    plan_dir = tmp_path / "plan"
    sc = tmp_path / "three.toml"
    sc.write_text((MISSIONS / "default.toml").read_text().replace("count = 6", "count = 3"))
    assert main(["plan", str(sc), "--out", str(plan_dir)]) == 0
    _same_slot(plan_dir, "uav3", "uav2")
    out = tmp_path / "run"
    rc = main(["dryrun", str(plan_dir), "--out", str(out), "--speedup", "25", "--laps", "1",
               "--settle-laps", "0", "--no-land"])
    rep = json.loads((out / "report.json").read_text())
    assert rc == 1 and not rep["passed"]
    sep = [f for f in rep["failures"] if f.startswith("separation:")]
    assert sep and all("uav2 (" in f and "uav3 (" in f for f in sep), rep["failures"]
    s = rep["separation"]
    assert set(s["closest"]["pair"]) == {"uav2", "uav3"} and not s["separated"]
    # flying one mission side by side from the launch: a few metres apart at most, same altitude
    assert s["closest"]["horizontal_m"] < 10.0 and s["closest"]["vertical_m"] < 5.0
    for p in ("transit", "hold", "circle"):
        a = s["by_phase"][p]
        assert set(a["pair"]) == {"uav2", "uav3"} and not a["separated"], (p, a)
    named = {p for p in ds.PHASES if any(f"in the {p} phase" in f for f in sep)}
    assert {"transit", "hold", "circle"} <= named, sep
    assert all(" at t = " in f and " m apart horizontally" in f for f in sep)
    # the other pairs kept their distance: uav1 is never the one named
    assert all("uav1" not in f for f in sep)
    assert "BELOW THE MINIMUM" in (out / "report.md").read_text()


def _flown_run(out: Path, since_s: float):
    """A dry run's tracks (its report's time base), samples from since_s (plan time) on."""
    plan = json.loads((out / "plan" / "plan.json").read_text())
    tb = json.loads((out / "report.json").read_text())["time_base"]
    tracks = read_tlog(out / "telemetry.tlog")
    flown = {}
    for a in plan["aircraft"]:
        tr = tracks[a["sysid"]]
        off = tb["tlog_epoch_s"] + tb["t0_vehicle_s"][a["name"]]
        e, n = tr.enu_m(plan["convoy_lat_deg"], plan["convoy_lon_deg"], earth=earth_of(plan))
        f = ds.flown_track(a["name"], tr, off, e, n)
        k = f.t_s >= since_s
        flown[a["name"]] = replace(f, t_s=f.t_s[k], east_m=f.east_m[k], north_m=f.north_m[k],
                                   alt_amsl_m=f.alt_amsl_m[k], relative_alt_m=f.relative_alt_m[k],
                                   groundspeed_mps=f.groundspeed_mps[k])
    return plan, flown


def test_a_late_aircraft_is_reslotted_not_steered_through_its_neighbours(tmp_path, default_common):
    """uav3 starts 12 s late (2.1 entry spacings): its join lands it just behind uav5. Kept to
    its own slot, phase keeping dragged it through uav5 and then uav4 (0.4 m apart on the circle,
    coverage 91.8 %, uav3 6.3 s off its slot); re-slotted (control.phase.reslot) it takes uav5's
    slot, uav5 and uav4 move up one each, and nobody passes anybody."""
    # the default launched all at T0 (its missions' own timing): a crew launch's hold would
    # release the late aircraft onto its slot's beat instead
    out = tmp_path / "late"
    rc = main(["dryrun", str(default_common), "--out", str(out), "--speedup", "25", "--laps", "2",
               "--late", "uav3=12", "--no-land"])
    rep = json.loads((out / "report.json").read_text())
    assert rep["coverage"]["covered_fraction"] >= 0.995, rep["failures"]
    assert not any("off its slot" in f or f.startswith("coverage") for f in rep["failures"]), rep["failures"]
    # what is left is the late join itself, on top of uav5: reported, and it fails the run
    sep = [f for f in rep["failures"] if f.startswith("separation:")]
    assert rc == 1 and sep and all("uav3 (" in f and "uav5 (" in f for f in sep), rep["failures"]
    # ... and it is over by the coverage window: from then on every pair is separated
    t_from = rep["window_s"][0]
    assert all(a is None or a["t_s"] < t_from for a in (rep["separation"]["by_phase"].get(p) for p in ("join", "circle"))
               if a is not None and not a["separated"])
    plan, flown = _flown_run(out, since_s=t_from)
    check, _ = ds.measure(plan, flown)
    assert check.separated and check.by_phase["circle"].horizontal_m > 60.0, check.closest
