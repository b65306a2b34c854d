"""ArduPilot SITL's world is ArduPilot's flat sphere, not WGS-84 (convoy_mav.geo "ardupilot").

The recording `sitl_tests/data/arduplane/geodesy-field1000` is a real ArduPlane SITL flight of the
lab cell field1000-slack2-calm (five aircraft, common start), planned on WGS-84 as a real flight
would be. Each aircraft leaves its staging loiter on a straight leg to its join point, legs of
770-1,250 m in five directions. SITL moved its aircraft with ArduPilot's location maths
(SIM_Aircraft::update_position), so a leg's length in the SITL's metres is its WGS-84 length
times 1.0034 north-south and 0.9989 east-west at 35 deg S: the legs' time errors spread with their
direction, by what geo predicts, and that spread was what left the thinnest lab cells a few tenths
of a point short with `--start common`. The fake ArduPlane reproduces it with SIM_EARTH_SITL.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from convoy_mav import geo
from convoy_mav.dryrun.run import DryRunOptions, run_dryrun
from convoy_mav.formats.tlog import read_tlog
from convoy_mav.lab.arduplane import SITL_LIKE_PARAMS

FIXTURE = Path(__file__).resolve().parents[1] / "data" / "arduplane" / "geodesy-field1000"


def test_ardupilot_earth_is_its_location_maths():
    # AP_Common/Location: LATLON_TO_M = 0.011131884502145034 m per 1e-7 degree, longitude * cos(lat)
    lat0, lon0 = -35.3632621, 149.1652374
    lat, lon, _ = geo.enu2geodetic(0.0, 1000.0, 0.0, lat0, lon0, 0.0, earth="ardupilot")
    assert (lat - lat0) * 1e7 * 0.011131884502145034 == pytest.approx(1000.0, abs=1e-6)
    lat, lon, _ = geo.enu2geodetic(1000.0, 0.0, 0.0, lat0, lon0, 0.0, earth="ardupilot")
    assert (lon - lon0) * 1e7 * 0.011131884502145034 * math.cos(math.radians(lat0)) == pytest.approx(1000.0, abs=1e-6)
    for e, n in ((1234.5, -987.6), (-20000.0, 15000.0)):
        back = geo.geodetic2enu(*geo.enu2geodetic(e, n, 5.0, lat0, lon0, 0.0, earth="ardupilot"), lat0, lon0, 0.0,
                                earth="ardupilot")
        assert back == pytest.approx((e, n, 5.0), abs=1e-6)
    # a WGS-84 kilometre north is 1.0034 km of ArduPilot's sphere here, a kilometre east 0.9989
    la, lo, _ = geo.enu2geodetic(0.0, 1000.0, 0.0, lat0, lon0, 0.0)
    assert geo.geodetic2enu(la, lo, 0.0, lat0, lon0, 0.0, earth="ardupilot")[1] == pytest.approx(1003.35, abs=0.05)
    la, lo, _ = geo.enu2geodetic(1000.0, 0.0, 0.0, lat0, lon0, 0.0)
    assert geo.geodetic2enu(la, lo, 0.0, lat0, lon0, 0.0, earth="ardupilot")[0] == pytest.approx(998.87, abs=0.05)
    with pytest.raises(ValueError, match="earth"):
        geo.enu2geodetic(0.0, 0.0, 0.0, lat0, lon0, 0.0, earth="flat")


def _gate_s(t, e, n, p, u) -> float:
    """When the track crosses the line through p square to u (first time), seconds."""
    s = (e - p[0]) * u[0] + (n - p[1]) * u[1]
    i = int(np.nonzero((s[:-1] < 0) & (s[1:] >= 0))[0][0])
    return float(t[i] + (t[i + 1] - t[i]) * -s[i] / (s[i + 1] - s[i]))


def _leg_errors(plan: dict, tlog: Path) -> dict[str, tuple[float, float]]:
    """Per aircraft: (flown - planned time of the straight leg from the staging exit to the join,
    s; what ArduPilot's sphere predicts for it, s). Positions read on WGS-84, as planned."""
    lat0, lon0 = plan["convoy_lat_deg"], plan["convoy_lon_deg"]
    tracks = read_tlog(tlog)
    out = {}
    for a in plan["aircraft"]:
        ev = {x["name"]: x for x in a["timeline"]["events"]}
        E = np.array([ev["staging_exit"]["e_m"], ev["staging_exit"]["n_m"]])
        J = np.array([ev["join"]["e_m"], ev["join"]["n_m"]])
        u = (J - E) / np.linalg.norm(J - E)
        tr = tracks[a["sysid"]]
        e, n = tr.enu_m(lat0, lon0)
        flown = _gate_s(tr.time_s, e, n, J, u) - _gate_s(tr.time_s, e, n, E, u)
        planned = ev["join"]["t_s"] - ev["staging_exit"]["t_s"]
        sph = [geo.geodetic2enu(*geo.enu2geodetic(p[0], p[1], 0.0, lat0, lon0, 0.0)[:2], 0.0, lat0, lon0, 0.0,
                                earth="ardupilot")[:2] for p in (E, J)]
        ratio = math.dist(*sph) / float(np.linalg.norm(J - E))
        out[a["name"]] = (flown - planned, planned * (ratio - 1.0))
    return out


def _spread(xs) -> float:
    return max(xs) - min(xs)


def test_sitl_legs_are_long_or_short_by_their_direction_as_its_sphere_says():
    plan = json.loads((FIXTURE / "plan.json").read_text())
    assert not plan.get("sitl_earth")                       # laid out on WGS-84
    errs = _leg_errors(plan, FIXTURE / "telemetry.tlog")
    raw = [m for m, _p in errs.values()]
    resid = [m - p for m, p in errs.values()]
    # measured: raw 0.05-0.19 s (spread 0.145 s), predicted -0.05..+0.12 s, residual 0.075-0.102 s
    assert _spread(raw) > 0.12, errs
    assert _spread(resid) < 0.04, errs
    assert _spread(resid) < 0.3 * _spread(raw), errs
    # the aircraft whose leg runs nearest north-south (uav3, 164 deg) loses the most
    assert max(errs, key=lambda k: errs[k][0]) == max(errs, key=lambda k: errs[k][1]) == "uav3"


def test_the_fake_with_sitl_earth_flies_those_legs_like_sitl(tmp_path):
    """The same plan and missions on the fake ArduPlanes set up like the SITL (SIM_EARTH_SITL
    among SITL_LIKE_PARAMS): their legs err by direction as SITL's did; on WGS-84 they do not."""
    plan = json.loads((FIXTURE / "plan.json").read_text())
    real = _leg_errors(plan, FIXTURE / "telemetry.tlog")
    spreads = {}
    for earth in (1.0, 0.0):
        out = tmp_path / f"earth{earth:g}"
        rep = run_dryrun(FIXTURE, out, DryRunOptions(start="common", laps=0.5, speedup=10.0,
                                                             sim_params={**SITL_LIKE_PARAMS, "SIM_EARTH_SITL": earth}),
                         log=lambda *a, **k: None)
        assert all(u["status"] == "verified" for u in rep["upload"]), rep["upload"]
        fake = _leg_errors(plan, out / "telemetry.tlog")
        base = np.mean([m for m, _p in fake.values()])
        spreads[earth] = _spread([m for m, _p in fake.values()])
        if earth:
            rbase = np.mean([m for m, _p in real.values()])
            for name, (m, _p) in fake.items():      # relative to the fleet: what spacing sees
                assert abs((m - base) - (real[name][0] - rbase)) <= 0.04, (name, fake, real)
    assert spreads[1.0] > 0.12 and spreads[0.0] < 0.05, spreads
