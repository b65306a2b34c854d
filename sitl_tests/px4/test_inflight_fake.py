"""A mission rewritten in flight: the fake PX4 does what PX4's own SITL did, and `start` corrects a
PX4 circle with it (CI; no PX4 needed).

- The probes of record_inflight.py (DO_SET_MISSION_CURRENT; uploads marking the take-off, the
  loiter or nothing current; MISSION_SET_CURRENT) flown on a sped-up fake PX4 give PX4 SITL's
  answers, mission items and flown radii (sitl_tests/data/px4/inflight.json).
- The dry run of a PX4 plan whose loiter is commanded 20 % wide rewrites it in place: the fake
  PX4 never leaves the loiter item and flies the plan's circle by the third lap.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from record_inflight import ProbeRun, small_plan_dir

from convoy_mav.cli import main
from convoy_mav.control.circle import fit_circle
from convoy_mav.control.correct import Tolerance
from convoy_mav.formats.tlog import read_tlog
from convoy_mav.lab.events import read_events
from convoy_mav.link.connection import GroundStation
from convoy_mav.link.protocol import MissionClient, Timeouts
from convoy_mav.sim.fleet import Fleet

DATA = Path(__file__).resolve().parents[1] / "data" / "px4"
REAL = json.loads((DATA / "inflight.json").read_text())
SPEEDUP = 50.0


def _by_name(flights: list[dict]) -> dict[str, dict]:
    return {f["name"]: f for f in flights}


@pytest.fixture(scope="module")
def fake(tmp_path_factory):
    """The recorded probes, flown on one fake PX4 at SPEEDUP (1.8 laps after each upload that
    keeps the loiter current, a few seconds after the others: only their answers are compared)."""
    doc, seq, items = small_plan_dir(tmp_path_factory.mktemp("inflight") / "plan")
    assert seq == REAL["circle_seq"] and abs(items[seq].param3) == REAL["wrong_commanded_radius_m"]
    ac = doc["aircraft"][0]
    holder: dict = {}
    with Fleet(count=1, autopilot="px4", home=(doc["launch_lat_deg"], doc["launch_lon_deg"], 0.0),
               speedup=SPEEDUP) as fleet, \
            GroundStation(fleet.endpoints, on_message=lambda m: holder["run"].on_message(m)
                          if "run" in holder else None) as gs:
        link, info = gs.require([1], timeout_s=10.0)[1]
        c = MissionClient(link, 1, info.compid, Timeouts())
        run = holder["run"] = ProbeRun(link, c, seq, items, (ac["center_lat_deg"], ac["center_lon_deg"]))
        run.ask_streams(20_000)         # wall time: every 1 s of the vehicle's at SPEEDUP 50
        c.upload(items)
        deadline = time.monotonic() + 10.0
        while not run.pos and time.monotonic() < deadline:
            time.sleep(0.01)
        t_start = run.now_s()
        c.command(400, (1,), "arm")
        c.command(300, (0, 0), "MAV_CMD_MISSION_START")
        run.wait_join(30.0)
        flights = run.run(ac["commanded_radius_m"], REAL["wrong_commanded_radius_m"], 1.8, t_start,
                          brief=("wrong", "set_current_cmd", "mission_set_current"))
        held = c.download()
    return {"flights": _by_name(flights), "held": held, "seq": seq}


@pytest.mark.timeout(60)
def test_do_set_mission_current_is_refused_as_px4_refuses_it(fake):
    real = _by_name(REAL["flights"])["set_current_cmd"]
    assert real.get("command_result") == fake["flights"]["set_current_cmd"].get("command_result") is not None


def _seqs_after(f: dict) -> list[int]:
    """The MISSION_CURRENT seqs after a probe, in order, repeats and the seq it left dropped."""
    out = []
    for _t, s in f.get("seqs", []):
        if (out and out[-1] == s) or (not out and s == f.get("seq_before") and len(f["seqs"]) > 1):
            continue
        out.append(s)
    return out


@pytest.mark.timeout(60)
def test_an_upload_marking_the_take_off_current_restarts_the_mission_as_on_px4(fake):
    real, got = _by_name(REAL["flights"]), fake["flights"]
    seq = REAL["circle_seq"]
    r, f = _seqs_after(real["upload_item0_current"]), _seqs_after(got["upload_item0_current"])
    # PX4 in the air skips the take-off (and the speed item after it) and flies the mission
    # again from its first leg, toward the staging point (PX4 SITL: item 2 within 0.7 s)
    assert r[0] == f[0] == 2 and f[:len(r)] == r, (r, f)
    # MISSION_SET_CURRENT takes it back to the loiter
    assert _seqs_after(real["mission_set_current"]) == _seqs_after(got["mission_set_current"]) == [seq]


@pytest.mark.timeout(60)
@pytest.mark.parametrize("probe", ["upload_loiter_current", "upload_none_current"])
def test_an_upload_keeping_the_loiter_current_flies_its_new_radius_at_once_as_on_px4(fake, probe):
    real, got = _by_name(REAL["flights"])[probe], fake["flights"][probe]
    seq = REAL["circle_seq"]
    assert _seqs_after(real) == _seqs_after(got) == [seq]
    # the second lap after the upload: on the new radius, real and fake alike
    r2, f2 = real["laps"][1]["radius_m"], got["laps"][1]["radius_m"]
    assert abs(r2 - real["commanded_m"]) <= 1.5, real["laps"]
    assert abs(f2 - r2) <= 1.5, (real["laps"], got["laps"])


@pytest.mark.timeout(60)
def test_read_back_marks_the_item_flown_current_as_px4_does(fake):
    # the missions now end in their way home (missions/landing.py: two waypoints more before the
    # approach and NAV_LAND than the mission recorded on PX4 SITL): those are never current
    flags, real = [it.current for it in fake["held"]], REAL["read_back_current"]
    assert flags[:REAL["circle_seq"] + 1] == real[:REAL["circle_seq"] + 1] and not any(flags[REAL["circle_seq"] + 1:])
    assert not any(real[REAL["circle_seq"] + 1:])


@pytest.mark.timeout(60)
def test_dry_run_on_px4_rewrites_a_circle_commanded_20_percent_wide_in_place(tmp_path):
    doc, seq, items = small_plan_dir(tmp_path / "plan")
    ac = doc["aircraft"][0]
    out = tmp_path / "dry"
    main(["dryrun", str(tmp_path / "plan"), "--out", str(out), "--speedup", "50", "--laps", "3", "--no-land"])
    rep = json.loads((out / "report.json").read_text())
    tr = read_tlog(out / "telemetry.tlog")[1]
    ev = read_events(out / "telemetry.tlog")[1]
    join = ev.seq_start_s(seq)
    lap = float(doc["missions"]["lap_s"])
    e, n = tr.enu_m(ac["center_lat_deg"], ac["center_lon_deg"])

    def flown(k: int) -> float:
        m = (tr.time_s >= join + (k - 1) * lap) & (tr.time_s <= join + k * lap)
        return fit_circle(e[m], n[m]).radius_m

    corr = rep["aircraft"][0]["in_flight"]["corrections"]
    assert flown(1) - ac["radius_m"] > 0.15 * ac["radius_m"]
    assert corr and corr[0]["old_radius_m"] == abs(items[seq].param3) and all(c["ok"] for c in corr), corr
    assert abs(flown(3) - ac["radius_m"]) <= Tolerance().radius_m, (flown(1), flown(3), corr)
    assert [s for (t, s) in ev.current if t >= join] == [seq], ev.current     # never left the loiter
