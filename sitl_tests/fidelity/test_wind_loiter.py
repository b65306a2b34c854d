"""ArduPlane's protection loiter in a 6 m/s wind, flown by ArduPilot SITL (recorded,
sitl_tests/data/arduplane/wind6-*: lab cell field0-slack2-wind6, uav1, `dryrun --start common`).

In wind ArduPlane's circle does not lie about its commanded centre: the groundspeed, hence L1's
centripetal demand, changes round the lap and the roll lags it, so the circle settles a few metres
off, mostly across the wind (planner.l1.settled_circle). The recordings are the same cell planned
without that model (wind6-field0-uncompensated: loiter commanded at the planned centre) and with
it (wind6-field0: commanded at the planned centre moved back by LoiterModel.center_offset_m).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from convoy_mav.control.circle import fit_circle
from convoy_mav.formats.tlog import read_tlog
from convoy_mav.geo import geodetic2enu
from convoy_mav.missions.timeline import command_center
from convoy_mav.planner.loiter import loiter_model
from convoy_mav.planner.wind import wind_vector_mps

DATA = Path(__file__).resolve().parents[1] / "data" / "arduplane"


def _flown(name: str):
    """(plan.json's uav1, its loiter item's (lat, lon), the circle SITL flew from 60 s after the
    join to the end, as ENU metres about the planned centre)."""
    d = DATA / name
    plan = json.loads((d / "plan.json").read_text())
    rep = json.loads((d / "report.json").read_text())
    ac = plan["aircraft"][0]
    rows = [ln.split("\t") for ln in (d / "uav1.waypoints").read_text().splitlines()[1:]]
    loiter = [r for r in rows if int(r[3]) == 17][-1]          # NAV_LOITER_UNLIM
    tr = read_tlog(d / "telemetry.tlog")[ac["sysid"]]
    t = tr.time_s - rep["time_base"]["tlog_epoch_s"] - rep["time_base"]["t0_vehicle_s"][ac["name"]]
    t_join = next(e["t_s"] for e in ac["timeline"]["events"] if e["name"] == "join")
    e, n = tr.enu_m(ac["center_lat_deg"], ac["center_lon_deg"])
    keep = t > t_join + 60.0
    assert keep.sum() > 1000                                   # five laps at 5 Hz
    return plan, ac, (float(loiter[8]), float(loiter[9])), fit_circle(e[keep], n[keep])


def _model(plan, ac):
    sc = plan["scenario"]
    au = sc["autopilot"]
    return loiter_model("ardupilot", alt_amsl_m=ac["altitude_amsl_m"], airspeed_eas_mps=ac["airspeed_mps"],
                        l1_period_s=au["navl1_period_s"], sitl_pitot=au["sitl_pitot"],
                        wind_mps=sc["wind"]["speed_mps"], roll_limit_deg=au["roll_limit_deg"],
                        roll_tau_s=au["roll_time_constant_s"])


def _offset_enu(plan, model, radius_cmd_m, clockwise):
    """Where the model puts the flown centre from the commanded one (ENU metres): the opposite of
    how far the missions move the command back (timeline.command_center)."""
    wind = wind_vector_mps(plan["scenario"]["wind"]["speed_mps"], plan["scenario"]["wind"]["from_deg"])
    ce, cn = command_center((0.0, 0.0), model, radius_cmd_m, -1 if clockwise else 1, wind)
    return -ce, -cn


def test_sitl_circle_lies_off_its_commanded_centre_where_the_model_says():
    plan, ac, (lat, lon), flown = _flown("wind6-field0-uncompensated")
    # this plan commanded the planned centre itself
    assert math.dist((lat, lon), (ac["center_lat_deg"], ac["center_lon_deg"])) < 1e-6
    off = math.hypot(flown.center_east_m, flown.center_north_m)
    assert 2.5 < off < 4.5, off                                # SITL: 3.3 m
    pe, pn = _offset_enu(plan, _model(plan, ac), ac["commanded_radius_m"], ac["direction"] == "cw")
    # the model's offset: 2.9 m, within 0.6 m of where SITL's centre went, and the same way
    assert math.dist((flown.center_east_m, flown.center_north_m), (pe, pn)) < 0.6
    # radius: the model's flown radius in this wind within 0.6 m of SITL's
    assert flown.radius_m == pytest.approx(_model(plan, ac).flown_m(ac["commanded_radius_m"]), abs=0.6)


def test_sitl_circle_flies_about_the_planned_centre_once_commanded_off_it():
    plan, ac, (lat, lon), flown = _flown("wind6-field0")
    # the loiter item was moved back by the model's offset of the day (2.9 m), across the wind ...
    e, n, _u = geodetic2enu(lat, lon, 0.0, ac["center_lat_deg"], ac["center_lon_deg"], 0.0)
    assert math.hypot(e, n) == pytest.approx(ac["commanded_center_offset_m"], abs=0.05)
    assert 2.5 < ac["commanded_center_offset_m"] < 3.5
    pe, pn = _offset_enu(plan, _model(plan, ac), ac["commanded_radius_m"], ac["direction"] == "cw")
    assert (e * pe + n * pn) / (math.hypot(e, n) * math.hypot(pe, pn)) < -0.99   # against today's model's
    # ... and SITL then flew its circle about the planned centre (0.5 m off, was 3.3)
    assert math.hypot(flown.center_east_m, flown.center_north_m) < 1.0
    assert flown.radius_m == pytest.approx(ac["expected_flown_radius_m"], abs=0.6)
    assert np.isfinite(flown.rms_residual_m) and flown.rms_residual_m < 2.0
