"""ArduPilot's ArduPlane SITL, driven exactly as a user drives it (see conftest.py for how to run).

What is asserted is what the project relies on: missions upload, verify, back up and restore on
the real autopilot; its loiters are flown at R x EAS2TAS^2 plus the L1 offset at two field
elevations; the staging hold is left where ArduPlane's exit rule says and when the timeline
says; and `dryrun --connect` flies a small fleet end to end.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from convoy_mav.cli import main
from convoy_mav.dryrun.run import DryRunOptions, run_dryrun
from convoy_mav.export import read_plan_dir, write_plan_dir
from convoy_mav.formats.tlog import read_tlog
from convoy_mav.lab.events import read_events
from convoy_mav.lab.scenarios import scenario_toml
from convoy_mav.lab.sitl_dryrun import fleet_for
from convoy_mav.link.connection import GroundStation
from convoy_mav.link.protocol import MissionClient, same_mission
from convoy_mav.link.ready import wait_ready
from convoy_mav.link.upload import upload_fleet
from convoy_mav.plan import make_plan
from convoy_mav.scenario import parse_scenario
from convoy_mav.sim.kinematics import eas2tas_isa

pytestmark = pytest.mark.timeout(600)


def _plan(tmp_path: Path, name: str, **kw):
    text = scenario_toml(name, **kw)
    sc = tmp_path / f"{name}.toml"
    sc.write_text(text)
    return sc, make_plan(parse_scenario(tomllib.loads(text), source=str(sc)))


def _download(endpoint: str, sysid: int):
    with GroundStation([endpoint]) as gs:
        link, info = gs.require([sysid], timeout_s=10.0)[sysid]
        return MissionClient(link, sysid, info.compid).download()


def test_upload_verify_backup_and_restore_on_the_real_vehicle(tmp_path):
    _sc, plan = _plan(tmp_path, "one", field_m=584.0, sensor_radius_m=70.0, count=1)
    _sc2, plan2 = _plan(tmp_path, "two", field_m=584.0, sensor_radius_m=90.0, count=1)
    first, second = tmp_path / "first", tmp_path / "second"
    write_plan_dir(plan, first)
    write_plan_dir(plan2, second)
    with fleet_for(plan) as fleet:
        ep = fleet.endpoints[0]
        # right after boot it has no fix and no home: wait as a user would (upload checks the
        # vehicle's home against the plan's launch point)
        with GroundStation([ep]) as gs:
            link, info = gs.require([1], timeout_s=30.0)[1]
            assert wait_ready({"uav1": (link, 1, info.compid)}, timeout_s=120.0)["uav1"].ready
        up = upload_fleet(first, [ep], progress=False)
        assert up.ok and up.outcomes[0].status == "verified"
        _doc, missions = read_plan_dir(first)
        held = _download(ep, 1)
        assert same_mission(missions["uav1"], held, "ardupilot") is None     # read back item by item
        up2 = upload_fleet(second, [ep], progress=False)
        assert up2.ok
        backups = sorted((second / "backups").glob("uav1-sysid1-*.waypoints"))
        assert backups, "the mission the vehicle held was not backed up"
        from convoy_mav.formats import waypoints
        assert same_mission(waypoints.loads(backups[-1].read_text()), held, "ardupilot") is None
        # putting the backup back (what upload does after a failed transfer) restores it exactly
        restore = tmp_path / "restore"
        restore.mkdir()
        doc = json.loads((second / "plan.json").read_text())
        (restore / "uav1.waypoints").write_text(backups[-1].read_text())
        doc["aircraft"][0]["files"]["waypoints"] = "uav1.waypoints"
        (restore / "plan.json").write_text(json.dumps(doc))
        assert upload_fleet(restore, [ep], progress=False).ok
        assert same_mission(missions["uav1"], _download(ep, 1), "ardupilot") is None


@pytest.mark.parametrize("field_m", [0.0, 1500.0])
def test_loiter_radius_and_staging_exit_at_two_field_elevations(tmp_path, field_m):
    sc, plan = _plan(tmp_path, f"field{field_m:g}", field_m=field_m, sensor_radius_m=70.0, count=1)
    with fleet_for(plan) as fleet:
        rep = run_dryrun(sc, tmp_path / "out", DryRunOptions(connect=tuple(fleet.endpoints), start="common",
                                                             laps=3.0), log=lambda *a, **k: None)
    doc = json.loads((tmp_path / "out" / "plan" / "plan.json").read_text())
    ac, flown = doc["aircraft"][0], rep["aircraft"][0]["flown"]
    cmd = ac["commanded_radius_m"]
    k2 = eas2tas_isa(field_m + ac["altitude_m"]) ** 2
    # AP_L1_Control::loiter_radius with NAVL1_LIM_BANK = 0: R x EAS2TAS^2 (the field elevation
    # from the EKF origin, taken because the aircraft was armed normally), then L1 flies wide
    assert cmd * k2 + 2.0 <= flown["mean_radius_m"] <= cmd * k2 + 12.0, (cmd, k2, flown)
    assert flown["max_radius_m"] - flown["min_radius_m"] < 5.0
    # the staging LOITER_TURNS: held about as long as the timeline says (the whole flight's
    # timing is SITL-skewed at altitude by its airspeed artifact; the hold alone is not much),
    # and left where ArduPlane's rule says, the ground course on the next waypoint (10 deg)
    ev = read_events(tmp_path / "out" / "telemetry.tlog")[1]
    seq = {it["role"]: it["seq"] for it in ac["timeline"]["items"]}
    t_arrive, t_exit = ev.seq_start_s(seq["staging"]), ev.seq_start_s(seq["join"])
    tl = {e["name"]: e for e in ac["timeline"]["events"]}
    planned_hold = tl["staging_exit"]["t_s"] - tl["staging_arrive"]["t_s"]
    assert abs((t_exit - t_arrive) - planned_hold) <= 3.0, (t_exit - t_arrive, planned_hold)
    if field_m == 0.0:      # at sea level SITL's airspeed is a real one: the timeline holds
        assert abs(t_exit - ev.mode_at(10) - tl["staging_exit"]["t_s"]) <= 3.0
    tracks = read_tlog(tmp_path / "out" / "telemetry.tlog")[1]
    k = int(np.searchsorted(tracks.time_s, t_exit))
    e, n = tracks.enu_m(doc["convoy_lat_deg"], doc["convoy_lon_deg"])
    je, jn = tl["join"]["e_m"], tl["join"]["n_m"]
    bearing = math.degrees(math.atan2(je - e[k], jn - n[k])) % 360
    course = float(tracks.heading_deg[k])
    assert abs((bearing - course + 180) % 360 - 180) <= 15.0, (bearing, course)
    assert rep["flown"]["start"] == "common" and rep["flown"]["vehicles"] == "connected"


def test_dryrun_connect_flies_a_small_fleet_from_the_cli(tmp_path, capsys):
    sc, plan = _plan(tmp_path, "three", field_m=584.0, sensor_radius_m=80.0, count=3)
    with fleet_for(plan) as fleet:
        conns = [x for ep in fleet.endpoints for x in ("--connect", ep)]
        rc = main(["dryrun", str(sc), *conns, "--out", str(tmp_path / "out"), "--laps", "2"])
    assert rc in (0, 1)                              # a verdict, not an error
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert [u["status"] for u in rep["upload"]] == ["verified"] * 3
    assert rep["flown"]["vehicles"] == "connected" and rep["flown"]["start"] == "scheduled"
    assert sorted(v["sysid"] for v in rep["flown"]["ready"].values()) == [1, 2, 3]
    assert all(a["started"] and a.get("flown") for a in rep["aircraft"])
    assert (tmp_path / "out" / "coverage.png").stat().st_size > 10000
    md = (tmp_path / "out" / "report.md").read_text()
    assert "vehicles run by the user" in md and "armed normally" in md
    out = capsys.readouterr().out
    assert "uav3: ready to arm" in out
    assert math.isfinite(rep["coverage"]["covered_fraction"])


def _fly_edited_circle(tmp_path: Path, name: str, edit):
    """A one-aircraft plan whose protection loiter item is changed by `edit(item) -> item` (its
    .waypoints only: plan.json still says which circle to fly), flown with `dryrun --connect`
    (scheduled start, in-flight correction on). Returns (report, plan.json aircraft, the edited
    item, lap_fit(k) -> CircleStats of the k-th lap after joining, fitted to the telemetry)."""
    from convoy_mav.dryrun.track import circle_stats
    from convoy_mav.formats import waypoints

    _sc, plan = _plan(tmp_path, name, field_m=0.0, sensor_radius_m=70.0, count=1)
    plan_dir = tmp_path / "plan"
    write_plan_dir(plan, plan_dir)
    doc = json.loads((plan_dir / "plan.json").read_text())
    ac = doc["aircraft"][0]
    seq = [it["seq"] for it in ac["timeline"]["items"] if it["role"] == "circle"][0]
    p = plan_dir / ac["files"]["waypoints"]
    items = waypoints.loads(p.read_text())
    items[seq] = edit(items[seq])
    p.write_text(waypoints.dumps(items))
    (plan_dir / ac["files"]["qgc_plan"]).unlink(missing_ok=True)
    with fleet_for(plan) as fleet:
        rep = run_dryrun(plan_dir, tmp_path / "out", DryRunOptions(connect=tuple(fleet.endpoints), laps=3.0),
                         log=lambda *a, **k: None)
    tr = read_tlog(tmp_path / "out" / "telemetry.tlog")[1]
    ev = read_events(tmp_path / "out" / "telemetry.tlog")[1]
    epoch = rep["time_base"]["tlog_epoch_s"]
    t = tr.time_s - epoch
    join = ev.seq_start_s(seq) - epoch
    lap = float(doc["missions"]["lap_s"])
    e, n = tr.enu_m(ac["center_lat_deg"], ac["center_lon_deg"])

    def lap_fit(k):
        m = (t >= join + (k - 1) * lap) & (t <= join + k * lap)
        return circle_stats(e[m], n[m])
    return rep, ac, items[seq], lap_fit


def test_in_flight_correction_pulls_a_loiter_commanded_20_percent_wrong_back_to_plan(tmp_path):
    """The plan's protection loiter commanded 20 % too wide: `start` (here through `dryrun
    --connect`, scheduled start) measures the circle ArduPlane flies, rewrites the loiter on the
    vehicle (upload + verify), restarts it with DO_SET_MISSION_CURRENT (without which ArduPlane
    keeps flying the old radius), and the flown radius, fitted independently to the telemetry's
    third lap after joining, is the plan's."""
    from dataclasses import replace

    from convoy_mav.control.correct import Tolerance
    from convoy_mav.formats import waypoints

    rep, ac, item, lap_fit = _fly_edited_circle(
        tmp_path, "wrong20", lambda it: replace(it, param3=float(round(it.param3 * 1.2))))
    wrong = item.param3
    first, third = lap_fit(1).fit_radius_m, lap_fit(3).fit_radius_m
    corr = rep["aircraft"][0]["in_flight"]["corrections"]
    print(f"\nSITL: commanded {abs(wrong):g} m for {ac['radius_m']:.1f} m planned; lap 1 flown {first:.1f} m, "
          f"lap 3 {third:.1f} m; corrections {[(c['t_s'], c['old_radius_m'], c['new_radius_m']) for c in corr]}")
    assert first - ac["radius_m"] > 0.12 * ac["radius_m"]     # flown wide: ~16 % (L1's offset does not scale)
    assert corr and corr[0]["old_radius_m"] == abs(wrong) and all(c["ok"] for c in corr)
    assert abs(third - ac["radius_m"]) <= Tolerance().radius_m, (first, third, corr)
    # the dry run flies its copy of the plan dir; upload backed the mission up before each rewrite
    held = waypoints.loads(sorted((tmp_path / "out" / "plan" / "backups").glob("uav1-*.waypoints"))[-1].read_text())
    assert abs(held[item.seq].param3) == corr[-1]["old_radius_m"]


def test_in_flight_correction_moves_a_loiter_commanded_off_centre_back(tmp_path):
    """The protection loiter's centre commanded 25 m east of the plan's: `start` (through
    `dryrun --connect`) measures the flown centre's offset on the real ArduPlane, rewrites the
    loiter's position and restarts it, and the circle fitted independently to the telemetry's
    third lap after joining is centred on the plan's within the tolerance."""
    from dataclasses import replace

    from convoy_mav.control.correct import Tolerance
    from convoy_mav.geo import enu2geodetic
    from convoy_mav.missions.items import deg_to_e7

    def shifted(it):
        lat, lon, _ = enu2geodetic(25.0, 0.0, 0.0, it.lat_deg, it.lon_deg, 0.0)
        return replace(it, x=deg_to_e7(lat), y=deg_to_e7(lon))

    rep, ac, _item, lap_fit = _fly_edited_circle(tmp_path, "offcentre", shifted)
    (off1, r1), (off3, r3) = [(lap_fit(k).center_offset_m, lap_fit(k).fit_radius_m) for k in (1, 3)]
    corr = rep["aircraft"][0]["in_flight"]["corrections"]
    print(f"\nSITL: centre commanded 25 m east; lap 1 flown {off1:.1f} m off (R {r1:.1f}), lap 3 {off3:.1f} m "
          f"off (R {r3:.1f}, planned {ac['radius_m']:.1f}); corrections "
          f"{[(c['t_s'], c['center_shift_m'], c['old_radius_m'], c['new_radius_m']) for c in corr]}")
    assert off1 > 15.0
    assert corr and any(c["center_shift_m"] > 15.0 for c in corr) and all(c["ok"] for c in corr)
    assert off3 <= Tolerance().center_m, (off1, off3, corr)
    assert abs(r3 - ac["radius_m"]) <= Tolerance().radius_m, (r1, r3, corr)
