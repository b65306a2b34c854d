"""`convoy-mav plan SCENARIO --out DIR`: the files, plan.json's content, golden files, the picture,
and atomic replacement of DIR."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from convoy_mav.errors import FormatError, MissionError
from convoy_mav.export import read_plan_dir, write_plan_dir
from convoy_mav.formats import geojson, kml, waypoints
from convoy_mav.missions.regen_golden import GOLDEN_SCENARIOS

from mission_fixtures import GOLDEN, REPO, built, plan_for

EXACT = (".waypoints", ".plan", ".geojson", ".kml")


def test_plan_dir_files_and_plan_json(exported):
    from convoy_mav.missions.build import default_timing

    # write_plan_dir writes the plan's own timing: ground release for a crew launch (the default
    # launches one every 30 s), the missions' own timing for a common start (px4)
    timings = {name: default_timing(plan_for(name)) for name in exported}
    assert timings == {"default": "release", "px4": "mission"}
    for name, d in exported.items():
        plan, fleet, missions, seqs = built(name, timings[name])
        names = sorted(p.name for p in d.iterdir())
        want = sorted([f"{a.name}{ext}" for a in plan.aircraft for ext in (".plan", ".waypoints")]
                      + ["plan.json", "plan.geojson", "plan.kml", "plan.png"])
        assert names == want
        doc, read = read_plan_dir(d)
        assert doc["missions"]["timing"] == timings[name]
        assert doc["n_aircraft"] == plan.n_aircraft and doc["turn_radius_m"] == plan.turn_radius_m
        assert doc["scenario"]["aircraft"]["count"] == plan.scenario.aircraft.count        # scenario as read
        assert doc["predicted_min_separation"]["min_m"] == pytest.approx(fleet.separation.min_m, abs=0.01)
        assert set(doc["predicted_min_separation"]["pair"]) <= {a.name for a in plan.aircraft}
        assert [s["name"] for s in doc["schedule"]] == [a.name for a in plan.aircraft]
        for ac, ap, f in zip(doc["aircraft"], plan.aircraft, fleet.flights):
            assert ac["files"] == {"waypoints": f"{ap.name}.waypoints", "qgc_plan": f"{ap.name}.plan"}
            assert (ac["sysid"], ac["autopilot"]) == (ap.sysid, ap.autopilot)
            assert len(read[ap.name]) == len(missions[ap.name])
            assert all(a.same_as(b, param_tol=0, z_tol_m=0, xy_tol=0) for a, b in zip(read[ap.name], missions[ap.name]))
            roles = {r["role"]: r for r in ac["timeline"]["items"]}
            assert roles["join"]["seq"] == seqs[ap.name]["join"]
            assert roles["join"]["end_s"] == pytest.approx(f.t_join_s, abs=1e-3)
            assert roles["staging"]["end_s"] == pytest.approx(f.t_exit_s, abs=1e-3)
            assert ac["timeline"]["entry_times_s"][0] == pytest.approx(f.entry_times_s[0], abs=1e-3)
        sched = {s["name"]: s for s in doc["schedule"]}
        for ap, f in zip(plan.aircraft, fleet.flights):
            assert sched[ap.name]["release_s"] == pytest.approx(f.t_exit_s, abs=1e-3)
            assert sched[ap.name]["release_seq"] == seqs[ap.name]["join"]
        feats = geojson.loads((d / "plan.geojson").read_text())
        roles = [f.properties["role"] for f in feats]
        assert roles.count("convoy") == 1 and roles.count("entry") == len(plan.aircraft)
        assert roles.count("transit") == roles.count("join_leg") == len(plan.aircraft) and "circle" in roles
        assert len(kml.loads((d / "plan.kml").read_text())) == len(feats)


def test_picture_is_a_real_png(exported):
    import matplotlib.image as mpimg

    for d in exported.values():
        data = (d / "plan.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
        img = mpimg.imread(str(d / "plan.png"))
        assert img.shape[0] >= 600 and img.shape[1] >= 600
        assert img[..., :3].std() > 0.05                   # not a blank canvas


@pytest.mark.parametrize("name", GOLDEN_SCENARIOS)
def test_golden_files(name, tmp_path):
    """Regenerate with `python -m convoy_mav.missions.regen_golden`."""
    gold = GOLDEN / name
    assert gold.is_dir(), f"{gold} missing: run python -m convoy_mav.missions.regen_golden"
    out = tmp_path / name
    write_plan_dir(plan_for(name), out)
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in gold.iterdir())
    for p in gold.iterdir():
        if p.suffix in EXACT:
            assert (out / p.name).read_text() == p.read_text(), f"{name}/{p.name} differs from golden"
    a, b = json.loads((out / "plan.json").read_text()), json.loads((gold / "plan.json").read_text())
    a.pop("scenario_source"), b.pop("scenario_source")             # the path it was read from
    assert a == b
    autopilot = plan_for(name).aircraft[0].autopilot
    first = waypoints.loads((gold / "uav1.waypoints").read_text())
    assert (first[0].command == 16 and first[0].frame == 0) == (autopilot == "ardupilot")    # home slot


def _snapshot(d: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def test_failed_export_leaves_old_dir_intact(tmp_path, monkeypatch):
    from dataclasses import replace

    from convoy_mav import export

    plan = plan_for("default")
    fleet = built("default")[1]
    d = tmp_path / "out"
    write_plan_dir(plan, d, fleet=fleet)
    (d / "notes.txt").write_text("operator notes")
    before = _snapshot(d)
    # a refusal: nothing written
    with pytest.raises(MissionError):
        write_plan_dir(plan, d, fleet=replace(fleet, options=replace(fleet.options, max_items=3)))
    assert _snapshot(d) == before
    # a failure half-way through writing: the aside build is thrown away
    calls = []
    real = export.atomic_write_text

    def failing(path, text):
        calls.append(path)
        if len(calls) == 5:
            raise OSError("disk full")
        real(path, text)

    monkeypatch.setattr(export, "atomic_write_text", failing)
    with pytest.raises(OSError):
        write_plan_dir(plan, d, fleet=fleet)
    monkeypatch.undo()
    assert len(calls) == 5 and _snapshot(d) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]          # no temp dirs left
    # success replaces the whole directory (the stray file goes)
    write_plan_dir(plan, d, fleet=fleet)
    assert "notes.txt" not in _snapshot(d)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_read_plan_dir_errors(tmp_path, exported):
    with pytest.raises(FormatError, match="plan.json: missing"):
        read_plan_dir(tmp_path)
    import shutil

    d = tmp_path / "copy"
    shutil.copytree(exported["px4"], d)
    (d / "uav2.waypoints").unlink()
    with pytest.raises(FormatError, match=r"uav2.waypoints: missing \(named in plan.json aircraft\[1\]"):
        read_plan_dir(d)
    (d / "plan.json").write_text("{not json")
    with pytest.raises(FormatError, match="not valid JSON"):
        read_plan_dir(d)


@pytest.mark.timeout(120)
def test_cli_plan_out_refusal_is_one_line_and_keeps_dir(tmp_path):
    """Through the real CLI: a refused mission exits 2 with one line and leaves DIR untouched."""
    scen = tmp_path / "fast.toml"
    text = (REPO / "missions" / "default.toml").read_text().replace("altitude_m = 100.0", "altitude_m = 600.0")
    scen.write_text(text)
    d = tmp_path / "out"
    d.mkdir()
    (d / "keep.txt").write_text("old")
    env = dict(os.environ, MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, "-m", "convoy_mav", "plan", str(scen), "--out", str(d)],
                       capture_output=True, text=True, env=env, cwd=REPO, timeout=100)
    assert r.returncode == 2, (r.stdout, r.stderr)
    err = [ln for ln in r.stderr.splitlines() if "error" in ln]
    assert len(err) == 1 and "uav1 item 3 (NAV_WAYPOINT): altitude 600.0 m is outside the limits" in err[0], r.stderr
    assert "Traceback" not in r.stderr
    assert sorted(p.name for p in d.iterdir()) == ["keep.txt"]
