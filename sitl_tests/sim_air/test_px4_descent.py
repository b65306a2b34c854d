"""The fake PX4 flies a descending leg as PX4 SIH did (sitl_tests/data/px4/crew_legs.json): at
FW_T_SINK_R_SP (2 m/s), and taking the waypoint only within NAV_FW_ALT_RAD (10 m) of its height.
The crew launch's release legs from layers 37-116 m up took 34-63 s on PX4 for 26-31 s planned;
the fake took them at 5 m/s and by distance alone, so its dry run passed a plan PX4 flew with two
aircraft 1.7 m apart."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from air_helpers import Mission, fly, make

DATA = Path(__file__).resolve().parents[1] / "data" / "px4"
DOC = json.loads((DATA / "crew_legs.json").read_text())
PX4_HOME = (47.397742, 8.545594, 488.0)


def _fake_leg_s(leg: dict) -> tuple[float, float]:
    """The fake PX4 on a straight leg of the recorded length, from the release height to the join
    waypoint, at the ground speed SIH held on its hold (no wind): (seconds, height at the join)."""
    a = make("px4", home=PX4_HOME, airspeed_mps=leg["hold_groundspeed_mps"], start_airborne=True,
             start_alt_m=leg["release_alt_m"], start_heading_deg=90.0)
    m = Mission("px4", home=PX4_HOME)
    m.add(16, at=(leg["straight_m"], 0.0), alt=DOC["join_alt_command_m"])            # the join
    m.add(17, at=(leg["straight_m"] + 200.0, 0.0), alt=DOC["join_alt_command_m"])    # the circle
    a.set_mission(m.items)
    assert a.start_mission()
    _ev, rows = fly(a, 200.0, until=lambda ac: ac.current_seq >= 1)
    assert a.current_seq >= 1, "join never taken"
    return float(rows[-1][0]), float(rows[-1][3])


@pytest.mark.parametrize("name", sorted(DOC["legs"]))
def test_fake_px4_flies_each_release_leg_as_px4_sih_did(name):
    leg = DOC["legs"][name]
    t_fake, alt_join = _fake_leg_s(leg)
    level_s = leg["straight_m"] / leg["hold_groundspeed_mps"]
    # within 10 s of PX4 (SITL's legs also begin with the turn off the hold, ~5 s; the fake's start
    # heading at the join)
    assert abs(t_fake - leg["flown_s"]) <= 10.0, (name, t_fake, leg["flown_s"])
    assert abs(alt_join - DOC["join_alt_command_m"]) <= 10.0 + 0.5
    drop = leg["release_alt_m"] - DOC["join_alt_command_m"]
    if (drop - 10.0) / 2.0 > level_s:
        # height-limited (the descent at 2 m/s outlasts the leg), as on PX4: slower than level
        assert leg["flown_s"] >= 1.2 * level_s and t_fake >= 1.2 * level_s, (name, t_fake, level_s)
        assert t_fake >= (drop - 10.0) / 2.0
