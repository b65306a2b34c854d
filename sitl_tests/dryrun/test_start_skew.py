"""The start skew of a common start, measured from the take-off rolls (dryrun.report), on a real
ArduPlane SITL flight (sitl_tests/data/arduplane/default-common) and on fake vehicles."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from convoy_mav.control.fleet import AircraftStatus, StartReport
from convoy_mav.dryrun.report import common_start_skew
from convoy_mav.dryrun.track import roll_start_s
from convoy_mav.formats.tlog import read_tlog
from convoy_mav.lab.events import read_events

FLIGHT = Path(__file__).resolve().parents[1] / "data" / "arduplane" / "default-common"
MAV_CMD_DO_SET_MODE = 176


def _status(name: str, sysid: int, t0_vehicle_s: float, time_scale: float) -> AircraftStatus:
    return AircraftStatus(name, sysid, started=True, t0_vehicle_s=t0_vehicle_s, time_scale=time_scale)


def _report(statuses: list, start_mode: str = "common") -> StartReport:
    return StartReport(statuses, lap_s=60.0, planned_first_entry_s={}, start_mode=start_mode)


def test_roll_start_is_interpolated_and_none_for_an_aircraft_already_moving():
    t = np.arange(0.0, 5.0, 0.2)
    gs = np.clip((t - 1.0) * 4.0, 0.0, None)            # rolls from 1.0 s at 4 m/s^2: 2 m/s at 1.5 s
    assert abs(roll_start_s(t, gs, after_s=0.0) - 1.5) < 1e-9
    assert roll_start_s(t, gs + 20.0, after_s=0.0) is None      # airborne at the start
    assert roll_start_s(t, np.zeros_like(t), after_s=0.0) is None


def test_sitl_rolls_follow_the_auto_acknowledgement_by_the_same_delay():
    """On the real SITL every aircraft begins its roll about 1.0-1.1 s after it acknowledged AUTO
    (the ack is stamped with the telemetry before it, so up to one sample early)."""
    plan = json.loads((FLIGHT / "plan.json").read_text())
    tracks, events = read_tlog(FLIGHT / "telemetry.tlog"), read_events(FLIGHT / "telemetry.tlog")
    delays = []
    for a in plan["aircraft"]:
        s = int(a["sysid"])
        ack = events[s].ack_s(MAV_CMD_DO_SET_MODE)
        delays.append(roll_start_s(tracks[s].time_s, tracks[s].groundspeed_mps, after_s=ack) - ack)
    assert len(delays) == 6 and 0.9 < min(delays) and max(delays) < 1.2, delays
    assert max(delays) - min(delays) < 0.15, delays


def test_skew_is_taken_out_but_for_what_a_start_at_1x_would_have_had():
    plan = json.loads((FLIGHT / "plan.json").read_text())
    tracks = read_tlog(FLIGHT / "telemetry.tlog")
    events = read_events(FLIGHT / "telemetry.tlog")
    epoch = 0.0
    # T0 as a ground station would have estimated it: each vehicle's ack, the third one 0.3 s late
    statuses = []
    for i, a in enumerate(plan["aircraft"]):
        s = int(a["sysid"])
        t0 = events[s].ack_s(MAV_CMD_DO_SET_MODE) + (0.3 if i == 2 else 0.0)
        statuses.append(_status(a["name"], s, t0, 10.0))
    skew = common_start_skew(_report(statuses), tracks, epoch)
    assert set(skew) == {a["name"] for a in plan["aircraft"]}
    third = plan["aircraft"][2]["name"]
    assert skew[third][0] < -0.2                  # it rolled 0.3 s "early" against its late T0
    for name, (sk, removed) in skew.items():
        assert abs(removed - 0.9 * sk) < 1e-9     # at 10x nine tenths of it is the speed-up's
    assert common_start_skew(_report(statuses, start_mode="scheduled"), tracks, epoch) == {}
    at_1x = [_status(x.name, x.sysid, x.t0_vehicle_s, 1.0) for x in statuses]
    assert all(removed == 0.0 for _, removed in common_start_skew(_report(at_1x), tracks, epoch).values())
