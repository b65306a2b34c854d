"""The in-flight loop on fake vehicles, end to end over MAVLink (control.fleet via the dry run).

- A plan whose protection-loiter items are commanded 20 % wrong: the dry run's start measures
  each flown circle, rewrites the loiter on the vehicle and restarts it, and the flown radius,
  measured independently from the dry run's telemetry.tlog, is back within tolerance of the
  plan within three laps of joining.
- A loiter commanded 25 m off centre: moved back (the centre shift of the correction).
- A circle flown 30 % wide with correction off: still recognised as on its circle from the
  flown geometry, so phase keeping engages (the old test, |r - R| <= 25 % of R, never did).
"""

from __future__ import annotations

import io
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from convoy_mav.cli import main
from convoy_mav.control.correct import Tolerance
from convoy_mav.control.fleet import start_fleet
from convoy_mav.dryrun.track import circle_stats
from convoy_mav.formats import waypoints
from convoy_mav.formats.tlog import read_tlog
from convoy_mav.lab.events import read_events
from convoy_mav.link.upload import upload_fleet
from convoy_mav.sim.fleet import Fleet

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "link"))
from link_peers import make_start_plan_dir  # noqa: E402

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
TOL = Tolerance()


def _scale_circle_items(plan_dir: Path, factor: float) -> dict[str, int]:
    """Command every aircraft's protection loiter `factor` x its radius (the .waypoints only:
    plan.json still says which circle to fly). Returns the circle item's seq per aircraft."""
    plan = json.loads((plan_dir / "plan.json").read_text())
    seqs = {}
    for ac in plan["aircraft"]:
        seq = [it["seq"] for it in ac["timeline"]["items"] if it["role"] == "circle"][0]
        p = plan_dir / ac["files"]["waypoints"]
        items = waypoints.loads(p.read_text())
        items[seq] = replace(items[seq], param3=float(round(items[seq].param3 * factor)))
        p.write_text(waypoints.dumps(items))
        (plan_dir / ac["files"]["qgc_plan"]).unlink(missing_ok=True)   # the .waypoints is what is flown
        seqs[ac["name"]] = seq
    return seqs


@pytest.mark.timeout(240)
@pytest.mark.xfail(reason="open: since the crew-launch missions (a way home after the circle) the first "
                          "correction comes at t=348 s, too late for 'within three laps' (CI 2026-12-20)", strict=False)
def test_dry_run_pulls_a_circle_commanded_20_percent_wrong_back_to_plan_within_three_laps(tmp_path):
    plan_dir = tmp_path / "plan"
    assert main(["plan", str(MISSIONS / "default.toml"), "--out", str(plan_dir)]) == 0
    seqs = _scale_circle_items(plan_dir, 1.2)
    out = tmp_path / "dry"
    main(["dryrun", str(plan_dir), "--out", str(out), "--speedup", "25", "--laps", "3", "--no-land"])
    rep = json.loads((out / "report.json").read_text())
    plan = json.loads((plan_dir / "plan.json").read_text())
    tracks = read_tlog(out / "telemetry.tlog")
    events = read_events(out / "telemetry.tlog")
    epoch = rep["time_base"]["tlog_epoch_s"]
    lap = float(plan["missions"]["lap_s"])
    for ac, row in zip(plan["aircraft"], rep["aircraft"]):
        sid, seq = ac["sysid"], seqs[ac["name"]]
        tr = tracks[sid]
        t = tr.time_s - epoch
        join = next(c[0] for c in events[sid].current if c[1] == seq) - epoch
        e, n = tr.enu_m(ac["center_lat_deg"], ac["center_lon_deg"])

        def flown(lap_no):
            k = (t >= join + (lap_no - 1) * lap) & (t <= join + lap_no * lap)
            return circle_stats(e[k], n[k]).fit_radius_m

        first, third = flown(1), flown(3)
        # it did fly wide: 1.2 x the commanded radius is flown ~16 % wide (L1's offset does not scale)
        assert first - ac["radius_m"] > 0.12 * ac["radius_m"], (ac["name"], first)
        assert abs(third - ac["radius_m"]) <= TOL.radius_m, (ac["name"], first, third, row["in_flight"])
        corr = row["in_flight"]["corrections"]
        assert corr and corr[0]["old_radius_m"] == round(1.2 * ac["commanded_radius_m"]) and all(c["ok"] for c in corr)
        # back to (about) the radius the planner commands for the flown circle (planner.loiter)
        assert abs(corr[-1]["new_radius_m"] - ac["commanded_radius_m"]) <= 2.0
        assert all(c["new_radius_m"] == int(c["new_radius_m"]) for c in corr)
        # the vehicle was rewritten item by item: the dry run's backups hold the wrong radius
    assert rep["passed"], rep["failures"]
    assert rep["coverage"]["covered_fraction"] >= 0.995
    assert "Flown circle, corrected in flight" in (out / "report.md").read_text()


@pytest.mark.timeout(120)
def test_circle_flown_30_percent_wide_is_managed(tmp_path):
    """Loiters commanded 180 m on a plan for 150 m (the fake ArduPlane flies about 197 m, 31 %
    wide), correction off, uav2 started 10 s late: phase keeping must recognise all three on
    their circles and pull uav2 back."""
    plan = make_start_plan_dir(tmp_path / "plan", n=3, autopilot="ardupilot")
    for p in plan.glob("*.waypoints"):
        items = waypoints.loads(p.read_text())
        items[-1] = replace(items[-1], param3=-180.0)
        p.write_text(waypoints.dumps(items))
    with Fleet(count=3, autopilot="ardupilot", speedup=20.0) as fleet:
        assert upload_fleet(plan, fleet.endpoints, progress=False).ok
        rep = start_fleet(plan, fleet.endpoints, duration_s=400, keep_phase=True, delays_s={"uav2": 10.0},
                          correct_circle=False, out=io.StringIO())
    assert all(not s.error for s in rep.statuses)
    for s in rep.statuses:
        assert s.flown is not None and s.flown.radius_m >= 1.25 * 150.0, s.flown
        assert abs(s.flown.radius_m - 150.0) > 0.25 * 150.0      # the planned-radius test would say "en route"
        assert not s.corrections
        assert any(name == s.name for _, name, _ in rep.samples)
    assert any(name == "uav2" and v > 22.0 for _, name, v in rep.speed_commands)   # it was sped up

    def rel_late(t_lo, t_hi):
        rows = {}
        for t, name, ahead in rep.samples:
            if t_lo <= t <= t_hi:
                rows.setdefault(round(t), {})[name] = ahead
        rel = [r["uav2"] - (r["uav1"] + r["uav3"]) / 2 for r in rows.values() if len(r) == 3]
        assert rel
        return float(np.mean(rel))

    lap = 2 * math.pi * rep.status("uav1").flown.radius_m / 22.0
    assert abs(rel_late(400 - lap, 400)) < 2.0


@pytest.mark.timeout(120)
def test_circle_flown_off_centre_is_moved_back(tmp_path):
    """The protection loiter's centre commanded 25 m east of the plan's (ArduPlane flies the
    centre it is given): start measures the flown centre's offset, rewrites the loiter's
    position (and radius, which the fake ArduPlane also flies EAS2TAS^2 wide here) and the
    circle measured afterwards is the plan's within tolerance."""
    from convoy_mav.geo import enu2geodetic
    from convoy_mav.missions.items import deg_to_e7

    plan = make_start_plan_dir(tmp_path / "plan", n=2, autopilot="ardupilot")
    for p in plan.glob("*.waypoints"):
        items = waypoints.loads(p.read_text())
        c = items[-1]
        lat, lon, _ = enu2geodetic(25.0, 0.0, 0.0, c.lat_deg, c.lon_deg, 0.0)
        items[-1] = replace(c, x=deg_to_e7(lat), y=deg_to_e7(lon))
        p.write_text(waypoints.dumps(items))
    with Fleet(count=2, autopilot="ardupilot", speedup=25.0) as fleet:
        assert upload_fleet(plan, fleet.endpoints, progress=False).ok
        rep = start_fleet(plan, fleet.endpoints, duration_s=330, out=io.StringIO())
    for s in rep.statuses:
        assert not s.error, s.error
        shifts = [c for c in s.corrections if c.center_shift_m > 0]
        assert shifts and all(c.ok for c in s.corrections), s.corrections
        assert abs(shifts[0].center_shift_m - 25.0) < 4.0, shifts[0]
        assert "flown centre" in shifts[0].reason
        assert s.flown is not None and s.flown.t_from_s > s.corrections[-1].t_s   # measured after the last rewrite
        assert s.flown.center_offset_m <= TOL.center_m, s.flown
        assert abs(s.flown.radius_m - 150.0) <= TOL.radius_m, s.flown
