"""The fake PX4 and the upload verification against what PX4's own SITL did (sitl_tests/data/px4).

CI runs these (no PX4 needed): if the PX4 storage rules, the feasibility check or the loiter
radius of the fake drift from the recorded PX4 behaviour, they fail. Tolerances:
- storage: every field of every item as PX4 read it back, params within 1e-4, z within 1 mm,
  x/y exact, NaN where PX4 gave NaN;
- feasibility: the same verdict (MISSION_CURRENT mission_state, MISSION_START result) and the
  same words (STATUSTEXT / EVENT texts), and the planned px4.toml missions pass the same check;
- loiter: the fake flies the recorded missions (same home, centre, radius, altitude) and its
  mean radius over the last 150 s is within 0.5 m of PX4's, the same direction, concentric
  within 1 m.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import pytest

from convoy_mav.dryrun.track import loiter_stats
from convoy_mav.formats.tlog import read_tlog
from convoy_mav.link.connection import Link
from convoy_mav.link.errors import CommandError
from convoy_mav.link.protocol import MissionClient, same_mission
from convoy_mav.missions.items import MissionItem
from convoy_mav.missions.storage import stored_view
from convoy_mav.sim import feasibility
from convoy_mav.sim.fleet import Fleet

DATA = Path(__file__).resolve().parents[1] / "data" / "px4"
PX4_HOME = (47.397742, 8.545594, 0.0)


def _load(name: str):
    return json.loads((DATA / name).read_text())


def _items(rows: list[dict]) -> list[MissionItem]:
    out = []
    for r in rows:
        r = {k: (math.nan if v is None and k.startswith(("param", "z")) else v) for k, v in r.items()}
        out.append(MissionItem(**r))
    return out


def _same_field(a: float, b: float, tol: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= tol


def _assert_items_equal(got: list[MissionItem], want: list[MissionItem]) -> None:
    assert len(got) == len(want)
    for g, w in zip(got, want):
        where = f"item {w.seq} (cmd {w.command})"
        assert (g.command, g.frame, g.x, g.y) == (w.command, w.frame, w.x, w.y), where
        for k in ("param1", "param2", "param3", "param4"):
            assert _same_field(getattr(g, k), getattr(w, k), 1e-4), f"{where} {k}: {getattr(g, k)} vs PX4 {getattr(w, k)}"
        assert _same_field(g.z, w.z, 1e-3), where


def test_storage_rules_are_what_px4_stored():
    d = _load("storage.json")
    sent, got = _items(d["sent"]), _items(d["got"])
    # the rules predict every field PX4 gave back ...
    _assert_items_equal([stored_view("px4", s) for s in sent], got)
    # ... so the verification accepts PX4's read-back, and the probe really exercises the rules:
    # without them the take-off pitch (15 -> 0) alone fails it
    assert same_mission(sent, got, "px4") is None
    raw = [a.same_as(b, param_tol=1e-3, z_tol_m=0.011) for a, b in zip(sent, got)]
    assert raw[0] is False and sent[0].param1 == 15.0 and got[0].param1 == 0.0
    # anything else that differs is still a failure
    tampered = list(got)
    tampered[3] = MissionItem(**{**got[3].__dict__, "param3": got[3].param3 + 1.0})
    assert "item 3 differs" in same_mission(sent, tampered, "px4")


def _fake_px4(**kw):
    return Fleet(count=1, autopilot="px4", home=PX4_HOME, speedup=kw.pop("speedup", 5.0), **kw)


@pytest.mark.timeout(60)
def test_fake_px4_stores_what_px4_stored():
    d = _load("storage.json")
    sent, want = _items(d["sent"]), _items(d["got"])
    with _fake_px4() as fleet, Link(fleet.endpoints[0]) as link:
        link.wait_vehicles(sysids=[1])
        c = MissionClient(link, 1)
        c.upload(sent)
        got = c.download()
    # current=1 on the first item is PX4's marker of the current seq, not stored data
    _assert_items_equal(got, want)


@pytest.mark.timeout(60)
def test_fake_px4_refuses_what_px4_refused_in_its_words():
    d = _load("feasibility.json")
    assert d["params"]["MIS_TKO_LAND_REQ"] == 2
    with _fake_px4() as fleet, Link(fleet.endpoints[0]) as link:
        link.wait_vehicles(sysids=[1])
        assert fleet.vehicles[0].params["MIS_TKO_LAND_REQ"] == d["params"]["MIS_TKO_LAND_REQ"]
        c = MissionClient(link, 1)
        t = time.monotonic()
        c.upload(_items(d["sent"]))
        # the verdict as PX4 gave it: the mission is stored as sent, and refused
        _assert_items_equal(c.download(), _items(d["held"]))
        assert c.mission_check(len(d["sent"]), t) is not None
        mc = link.latest(1, "MISSION_CURRENT")
        assert mc.mission_state == d["mission_current_after_upload"]["mission_state"]
        assert mc.total == d["mission_current_after_upload"]["total"]
        # the words: no STATUSTEXT for the rejection itself (PX4 sends it as an EVENT) ...
        assert [w for w in link.words(1, t, max_severity=7)] == \
            [w.replace("\t", " ").strip() for w in d["vehicle_words_after_upload"]]
        assert d["statustext_after_upload"] == []
        # ... and MISSION_START: the same MAV_RESULT and the same words
        t = time.monotonic()
        with pytest.raises(CommandError) as err:
            c.command(300, (0, 0), "MAV_CMD_MISSION_START", retries=0)
        assert err.value.result == d["mission_start_result"]
        said = [x["text"].replace("\t", " ").strip() for x in d["statustext_after_start"]]
        assert said and all(f'"{s}"' in str(err.value) for s in said)
        assert link.words(1, t, max_severity=7) == [w.replace("\t", " ").strip()
                                                     for w in d["vehicle_words_after_start"]]


def test_px4_event_ids_decode_to_px4s_words():
    """The EVENT ids PX4 sent for the refused mission and the denied start are the ones the
    ground side decodes (convoy_mav.link.px4_events: events::ID = FNV-1a of the name)."""
    from convoy_mav.link import px4_events

    d = _load("feasibility.json")
    ids = [int(x, 16) for x in d["event_ids_after_upload"]]
    assert px4_events.event_id("navigator_mis_land_missing") in ids
    assert px4_events.event_id("check_modes_mission") in ids
    assert [int(x, 16) for x in d["event_ids_after_start"]] == \
        [px4_events.event_id("commander_mission_start_denied_no_mission")]
    assert px4_events.decode(ids[0].to_bytes(4, "little"))[1] == d["vehicle_words_after_upload"][0]


def test_planned_px4_missions_pass_px4s_feasibility_check(tmp_path):
    """The bundled px4.toml, as planned, passes the check with PX4's recorded parameters; the
    pre-issue-11 form (no landing) does not."""
    from convoy_mav.missions.build import build_missions
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import load_scenario

    params = _load("params.json")
    plan = make_plan(load_scenario(Path(__file__).resolve().parents[2] / "missions" / "px4.toml"))
    _fleet, missions, _seqs = build_missions(plan)
    for name, items in missions.items():
        assert feasibility.check(items, params, home_alt_amsl_m=0.0) is None, name
        assert feasibility.check(items[:-2], params, home_alt_amsl_m=0.0) == feasibility.LANDING_REQUIRED


@pytest.mark.parametrize("stem", ["loiter_cw", "loiter_ccw"])
def test_fake_px4_flies_the_loiter_px4_flew(stem, tmp_path):
    from pymavlink.dialects.v20 import common as mavlink

    from convoy_mav.formats.tlog import TlogWriter
    from convoy_mav.sim.aircraft import Aircraft, SimItem

    meta = _load("loiter.json")
    fl = next(f for f in meta["flights"].values() if f["tlog"] == f"{stem}.tlog")
    (real,) = read_tlog(DATA / fl["tlog"]).values()
    want = loiter_stats(real, fl["centre_lat_deg"], fl["centre_lon_deg"], real.time_s[-1] - 150.0)
    params = _load("params.json")
    # the fake configured as the PX4 was: its trim airspeed, its defaults otherwise
    a = Aircraft(personality="px4", home_lat_deg=PX4_HOME[0], home_lon_deg=PX4_HOME[1],
                 home_alt_amsl_m=PX4_HOME[2], airspeed_mps=params["FW_AIRSPD_TRIM"])
    a.set_mission([SimItem(seq=i.seq, frame=i.frame, command=i.command, param1=i.param1, param2=i.param2,
                           param3=i.param3, param4=i.param4, x=i.x, y=i.y, z=i.z, autocontinue=1)
                   for i in _items(fl["mission_read_back"])])
    assert a.arm(True) and a.start_mission()
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    path = tmp_path / f"{stem}.tlog"
    with TlogWriter(path) as w:
        for _ in range(int(meta["fly_s"] * 10)):
            a.step(0.1)
            w.write(mavlink.MAVLink_global_position_int_message(
                round(a.time_s * 1000), round(a.lat_deg * 1e7), round(a.lon_deg * 1e7),
                round(a.alt_amsl_m * 1000), round(a.relative_alt_m * 1000),
                round(a.vel_north_mps * 100), round(a.vel_east_mps * 100), 0,
                round(a.heading_deg * 100) % 36000).pack(mav), 1_800_000_000_000_000 + round(a.time_s * 1e6))
    (sim,) = read_tlog(path).values()
    got = loiter_stats(sim, fl["centre_lat_deg"], fl["centre_lon_deg"], sim.time_s[-1] - 150.0)
    assert got.direction == want.direction == ("ccw" if fl["radius_p3"] < 0 else "cw")
    assert got.mean_radius_m == pytest.approx(want.mean_radius_m, abs=0.5)
    assert math.hypot(got.center_east_m - want.center_east_m, got.center_north_m - want.center_north_m) < 1.0
