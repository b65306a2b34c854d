"""Against PX4's own SITL (opt-in, marker `px4`; see conftest.py for how to run them).

One fresh SIH fixed-wing instance (sysid 1) at PX4's default home:
- a planned convoy mission (missions/px4.toml, first aircraft) uploads and VERIFIES through
  `upload_fleet` (PX4 drops the take-off pitch: the storage rules must know it), and PX4's
  feasibility check takes it (MISSION_CURRENT mission_state is not NO_MISSION);
- the pre-issue-11 mission (no landing) is refused, and the ground side reports PX4's own words
  for the upload (its EVENT) and for MISSION_START (DENIED, its STATUSTEXT), without retrying;
- the storage rules predict PX4's read-back of the probe mission the fixtures were made with.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from px4_sitl import GCS_URL, HOME_LAT_DEG, HOME_LON_DEG

from convoy_mav.link.connection import Link
from convoy_mav.link.errors import CommandError
from convoy_mav.link.protocol import MissionClient, same_mission
from convoy_mav.link.upload import load_plan_missions, upload_fleet

pytestmark = [pytest.mark.px4, pytest.mark.timeout(240)]

REPO = Path(__file__).resolve().parents[2]


def _ready(link: Link, sysid: int = 1, timeout_s: float = 90.0) -> None:
    deadline = time.monotonic() + timeout_s
    link.wait_vehicles(sysids=[sysid], timeout_s=timeout_s)
    while time.monotonic() < deadline:
        if link.latest(sysid, "HOME_POSITION") is not None:
            return
        link.send(lambda mav: mav.command_long_send(sysid, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0))
        time.sleep(1.0)
    pytest.fail(f"PX4 sysid {sysid}: no HOME_POSITION within {timeout_s:g} s")


def test_planned_mission_uploads_verified_and_passes_px4s_check(px4_one, tmp_path):
    from convoy_mav.export import write_plan_dir
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import load_scenario

    with Link(GCS_URL) as link:        # wait for the vehicle before the upload opens its own link
        _ready(link)
    plan = make_plan(load_scenario(REPO / "missions" / "px4.toml"))
    out = tmp_path / "plan"
    write_plan_dir(plan, out)
    # one aircraft of the four: a plan directory trimmed to uav1
    doc = json.loads((out / "plan.json").read_text())
    doc["aircraft"] = [a for a in doc["aircraft"] if a["name"] == "uav1"]
    (out / "plan.json").write_text(json.dumps(doc))
    report = upload_fleet(out, [GCS_URL], progress=False)
    assert report.ok, report.table()
    (o,) = report.outcomes
    assert o.status == "verified" and o.attempts == 1, report.table()
    with Link(GCS_URL) as link:
        c = MissionClient(link, 1)
        got = c.download()
        sent = list(load_plan_missions(out).aircraft[0].items)
        assert same_mission(sent, got, "px4") is None
        assert got[0].command == 22 and got[0].param1 == 0.0          # no pitch stored
        assert c.mission_check(len(got), time.monotonic() - 2.0) is None
        mc = link.latest(1, "MISSION_CURRENT")
        assert mc is not None and mc.mission_state != 1 and mc.total == len(got)


def test_mission_without_landing_is_refused_in_px4s_words(px4_one):
    from record_fixtures import no_landing_mission

    with Link(GCS_URL) as link:
        _ready(link)
        c = MissionClient(link, 1)
        t = time.monotonic()
        c.upload(no_landing_mission())
        why = c.mission_check(2, t)
        assert why is not None and "Landing waypoint/pattern required" in why, why
        with pytest.raises(CommandError) as err:
            c.command(300, (0, 0), "MAV_CMD_MISSION_START", retries=0)
        assert err.value.result == 2                                  # DENIED
        assert "Mission start denied! No valid mission" in str(err.value)


def test_storage_rules_predict_px4s_read_back(px4_one):
    from record_fixtures import probe_mission

    with Link(GCS_URL) as link:
        _ready(link)
        c = MissionClient(link, 1)
        sent = probe_mission()
        c.upload(sent)
        got = c.download()
        assert same_mission(sent, got, "px4") is None
        assert (HOME_LAT_DEG, HOME_LON_DEG) == (47.397742, 8.545594)
