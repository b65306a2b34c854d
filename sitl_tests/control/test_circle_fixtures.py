"""control.circle / control.correct against flights of the real ArduPlane (sitl_tests/data/arduplane).

Each recorded flight is replayed sample by sample (GLOBAL_POSITION_INT from the .tlog, read with
pymavlink through formats.tlog; MISSION_CURRENT through lab.events) into the same CircleWindow
start_fleet uses, as it would have seen them live. The reference radius is the dry run's own
measurement of that flight (report.json: mean distance from the commanded centre over the
coverage window), made by other code (dryrun.track.circle_stats) over a longer window.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from convoy_mav.control.circle import CircleWindow
from convoy_mav.control.correct import RadiusRelation, Tolerance, decide, stored_radius_m
from convoy_mav.control.fleet import RECOGNISE_ARC_RAD, circle_item
from convoy_mav.formats import waypoints
from convoy_mav.formats.tlog import read_tlog
from convoy_mav.lab.events import read_events

DATA = Path(__file__).resolve().parents[1] / "data" / "arduplane"
FLIGHTS = ("default-common", "single-field0", "single-field1500", "single-field2500")
TOL = Tolerance()


def _replay(flight: str):
    """Per aircraft: (plan aircraft, report row, join s, recognised s, first steady fit, last fit)."""
    plan = json.loads((DATA / flight / "plan.json").read_text())
    rep = json.loads((DATA / flight / "report.json").read_text())
    tracks = read_tlog(DATA / flight / "telemetry.tlog")
    events = read_events(DATA / flight / "telemetry.tlog")
    epoch = rep["time_base"]["tlog_epoch_s"]
    lap = float(plan["missions"]["lap_s"])
    rows = {r["aircraft"]: r for r in rep["aircraft"]}
    out = []
    for ac in plan["aircraft"]:
        items = waypoints.loads((DATA / flight / ac["files"]["waypoints"]).read_text())
        seq = [it["seq"] for it in ac["timeline"]["items"] if it["role"] == "circle"][0]
        t0 = rep["time_base"]["t0_vehicle_s"][ac["name"]]
        tr = tracks[ac["sysid"]]
        t = tr.time_s - epoch - t0
        cur = events[ac["sysid"]].current
        cur_t = np.array([c[0] for c in cur]) - epoch - t0
        cur_seq = [c[1] for c in cur]
        w = CircleWindow(ac["center_lat_deg"], ac["center_lon_deg"], settle_s=lap / 16, keep_s=1.5 * lap,
                         refit_s=lap / 24)
        join = recognised = steady = fit = None
        for i in range(len(t)):
            k = int(np.searchsorted(cur_t, t[i], side="right")) - 1
            on_item = k >= 0 and cur_seq[k] >= seq
            if on_item and join is None:
                join = float(t[i])
            w.add(float(t[i]), float(tr.lat_deg[i]), float(tr.lon_deg[i]), on_item)
            fit = w.measure(float(t[i]), TOL.rms_limit_m, recent_s=lap / 6)
            if fit is None:
                continue
            if recognised is None and w.on_circle(fit, max_rms_m=TOL.rms_limit_m(fit.radius_m),
                                                  min_arc_rad=RECOGNISE_ARC_RAD, off_tol_m=0.25 * fit.radius_m):
                recognised = float(t[i])
            if steady is None and fit.steady(TOL.rms_limit_m(fit.radius_m), TOL.min_arc_rad, TOL.max_drift_m):
                steady = fit
        assert circle_item(items, _timing(ac, seq)) == seq
        k = (t >= fit.t_from_s) & (t <= fit.t_to_s)
        ac = ac | {"groundspeed_mps": float(np.mean(tr.groundspeed_mps[k]))}    # from vx, vy
        out.append((ac, rows[ac["name"]], items, seq, lap, join, recognised, steady, fit))
    return out


class _timing:                      # the two fields circle_item reads
    def __init__(self, ac, seq):
        self.circle_seq = seq


@pytest.fixture(scope="module", params=FLIGHTS)
def replay(request):
    return request.param, _replay(request.param)


def test_fitted_radius_matches_the_flown_circle_within_half_a_metre(replay):
    flight, rows = replay
    for ac, row, items, seq, lap, join, recognised, steady, last in rows:
        want = row["flown"]["mean_radius_m"]
        assert steady is not None, (flight, ac["name"])
        # the first one-lap measurement, about a lap after joining, and the last
        assert abs(steady.radius_m - want) <= 0.5, (flight, ac["name"], steady.radius_m, want)
        assert abs(last.radius_m - want) <= 0.5, (flight, ac["name"], last.radius_m, want)
        assert steady.t_to_s - join <= 1.5 * lap
        assert steady.arc_rad >= TOL.min_arc_rad and steady.direction == (1 if ac["direction"] == "ccw" else -1)
        # ArduPlane loiters about the commanded centre (calm air)
        assert last.center_offset_m <= 1.0 and row["flown"]["center_offset_m"] <= 1.0
        # lap of the flown circle: its circumference at the groundspeed the autopilot reported
        # (GLOBAL_POSITION_INT vx, vy; calm air)
        assert last.lap_s == pytest.approx(2 * math.pi * last.radius_m / ac["groundspeed_mps"], rel=0.01)


def test_on_circle_is_recognised_from_the_flown_track_soon_after_joining(replay):
    """Every fixture flies its circle 1-35 % wider than planned (137.7-173.5 m for 113.9-128.4 m):
    recognised within a quarter lap of joining anyway (the planned radius plays no part)."""
    flight, rows = replay
    for ac, row, items, seq, lap, join, recognised, steady, last in rows:
        assert recognised is not None and 0 < recognised - join <= lap / 4, (flight, ac["name"], join, recognised)


def test_correction_from_the_real_flight_commands_the_radius_that_flies_the_plan(replay):
    flight, rows = replay
    for ac, row, items, seq, lap, join, recognised, steady, last in rows:
        it = items[seq]
        rel = RadiusRelation()
        c = decide(steady, planned_radius_m=ac["radius_m"], item=it, autopilot="ardupilot", relation=rel)
        err = steady.radius_m - ac["radius_m"]
        if abs(err) <= TOL.radius_m:
            assert c is None
            continue
        assert c is not None and c.old_radius_m == abs(it.param3)
        assert c.new_radius_m == stored_radius_m(c.new_radius_m, it.command, "ardupilot") == round(c.new_radius_m)
        # flown/commanded as measured on this flight: the new radius flies the plan within what
        # whole-metre storage allows
        gain = steady.radius_m / c.old_radius_m
        assert abs(c.new_radius_m * gain - ac["radius_m"]) <= 0.5 * gain + 1e-9
        assert not c.shifts_center
