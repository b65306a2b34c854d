"""The fake ArduPlane answers parameter reads as ArduPilot does (libraries/GCS_MAVLink/GCS_Param.cpp):
nothing for a name it does not have, a read by name answered with param_index -1 (65535 on
the wire), at most 20 requests pending (more are dropped, handle_param_request_read) and 5
answers per main-loop tick (send_parameter_async_replies)."""

from __future__ import annotations

import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from convoy_mav.sim.fleet import Fleet
from convoy_mav.sim.vehicle import PARAM_REPLIES_PER_TICK, PARAM_REQUESTS_PENDING
from sim_helpers import Gcs


def _values(gcs, seconds: float) -> list:
    return [m for m in gcs.drain(seconds) if m.get_type() == "PARAM_VALUE"]


def test_unknown_name_gets_no_answer_and_a_read_by_name_carries_index_minus_one():
    with Fleet(count=1, autopilot="ardupilot") as fleet, Gcs(fleet.endpoints[0]) as gcs:
        assert gcs.wait_heartbeat(sysid=1) is not None
        gcs.mav.param_request_read_send(1, 1, b"SIM_SPEEDUP", -1)      # ArduPilot SITL's, not the fake's
        gcs.mav.param_request_read_send(1, 1, b"NAVL1_PERIOD", -1)
        got = _values(gcs, 1.0)
        assert [m.param_id for m in got] == ["NAVL1_PERIOD"]
        assert got[0].param_index == 65535 and got[0].param_value == 15.0
        # by index: the index it asked for
        gcs.mav.param_request_read_send(1, 1, b"", 0)
        got = _values(gcs, 1.0)
        assert len(got) == 1 and got[0].param_index == 0 and got[0].param_count > 20
        gcs.mav.param_request_read_send(1, 1, b"", 5000)                 # no such index: nothing
        assert _values(gcs, 0.5) == []


def test_twenty_requests_pending_at_most_five_answers_a_tick():
    with Fleet(count=1, autopilot="ardupilot") as fleet, Gcs(fleet.endpoints[0]) as gcs:
        assert gcs.wait_heartbeat(sysid=1) is not None
        names = [n for n in sorted(fleet.vehicles[0].params) if len(n) <= 16][:PARAM_REQUESTS_PENDING + 5]
        assert len(names) == PARAM_REQUESTS_PENDING + 5
        # all in one datagram: they arrive in one main-loop tick, as a burst on a fast link does
        burst = b"".join(mavlink.MAVLink_param_request_read_message(1, 1, n.encode(), -1).pack(gcs.mav)
                         for n in names)
        gcs.conn.write(burst)
        t0 = time.monotonic()
        got = []
        while time.monotonic() - t0 < 1.5:
            m = gcs.conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.1)
            if m is not None:
                got.append((time.monotonic(), m.param_id))
        assert [n for _, n in got] == names[:PARAM_REQUESTS_PENDING]        # the last 5 were dropped
        # 5 a tick at 50 Hz: 20 answers take at least 3 further ticks
        assert got[-1][0] - got[0][0] >= (PARAM_REQUESTS_PENDING // PARAM_REPLIES_PER_TICK - 1) * 0.02 - 0.005


def test_px4_is_unchanged_and_param_set_is_announced_like_ardupilot():
    with Fleet(count=1, autopilot="ardupilot") as fleet, Gcs(fleet.endpoints[0]) as gcs:
        assert gcs.wait_heartbeat(sysid=1) is not None
        gcs.mav.param_set_send(1, 1, b"WP_LOITER_RAD", 85.0, mavlink.MAV_PARAM_TYPE_REAL32)
        pv = gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "WP_LOITER_RAD", sysid=1)
        assert pv.param_value == 85.0 and pv.param_index == 65535    # GCS::send_parameter_value: -1
    with Fleet(count=1, autopilot="px4") as fleet, Gcs(fleet.endpoints[0]) as gcs:
        assert gcs.wait_heartbeat(sysid=1) is not None
        gcs.mav.param_request_read_send(1, 1, b"NAV_LOITER_RAD", -1)
        pv = gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "NAV_LOITER_RAD", sysid=1)
        assert pv is not None and pv.param_index == sorted(fleet.vehicles[0].params).index("NAV_LOITER_RAD")
