"""The vehicle side of the mission protocol, driven directly (no sockets): every edge case of
the MAVLink mission protocol, with each personality's real habits (see protocol.py)."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from convoy_mav.sim.personality import ARDUPILOT, PX4, px4_custom_mode
from convoy_mav.sim.protocol import MissionServer, WireItem, ardupilot_stored

GCS = (255, 190)
OTHER_GCS = (254, 190)
HOME = WireItem(seq=0, frame=0, command=16, x=-353632620, y=1491652370, z=584.0)
LAT, LON = -353600000, 1491600000


def msg(m, src=GCS):
    """A pymavlink message as if it had arrived from `src` (sysid, compid)."""
    buf = m.pack(mavlink.MAVLink(None, srcSystem=src[0], srcComponent=src[1]))
    return mavlink.MAVLink(None).parse_buffer(buf)[0]


def count(n, mtype=0, src=GCS):
    return msg(mavlink.MAVLink_mission_count_message(1, 1, n, mtype), src)


def item(seq, command=16, frame=6, p1=0.0, p2=0.0, p3=0.0, p4=0.0, z=100.0, mtype=0, src=GCS, x=LAT, y=LON):
    return msg(mavlink.MAVLink_mission_item_int_message(1, 1, seq, frame, command, 0, 1, p1, p2, p3, p4,
                                                        x + seq, y, z, mtype), src)


def types(out):
    return [m.get_type() for m in out]


def acks(out):
    return [m.type for m in out if m.get_type() == "MISSION_ACK"]


def server(p, **kw):
    changes = []
    s = MissionServer(p, capacity=kw.pop("capacity", 100), home=lambda: HOME,
                      on_change=changes.append, **kw)
    s.changes = changes
    return s


def upload(s, items, src=GCS, t=0.0):
    out = s.handle(count(len(items), src=src), t)
    for it in items:
        assert out and out[-1].get_type() in ("MISSION_REQUEST", "MISSION_REQUEST_INT"), types(out)
        assert out[-1].seq == it.seq
        out = s.handle(it, t)
    return out


def mission(n, command=16):
    return [item(i, command) for i in range(n)]


@pytest.mark.parametrize("p, request_type", [(ARDUPILOT, "MISSION_REQUEST"), (PX4, "MISSION_REQUEST_INT")])
def test_upload_asks_with_the_personalitys_request_and_acks_accepted(p, request_type):
    s = server(p)
    out = s.handle(count(3), 0.0)
    assert types(out) == [request_type] and out[0].seq == 0
    assert (out[0].target_system, out[0].target_component) == GCS
    out = upload(s, mission(3))
    assert acks(out) == [mavlink.MAV_MISSION_ACCEPTED]
    assert len(s.store[0]) == 3 and not s.busy


def test_ardupilot_download_returns_home_in_slot_0_and_float_frames():
    s = server(ARDUPILOT)
    upload(s, [item(0, z=0.0), item(1, 22, z=80.0), item(2, 17, p3=-150.0, z=100.0)])
    out = s.handle(msg(mavlink.MAVLink_mission_request_list_message(1, 1, 0)), 1.0)
    assert types(out) == ["MISSION_COUNT"] and out[0].count == 3
    got = [s.handle(msg(mavlink.MAVLink_mission_request_int_message(1, 1, i, 0)), 1.0)[0] for i in range(3)]
    assert (got[0].command, got[0].frame, got[0].x, got[0].y, got[0].z) == (16, 0, HOME.x, HOME.y, 584.0)
    assert [g.frame for g in got[1:]] == [3, 3]        # sent in 6, back in 3 (measured on ArduPlane)
    assert got[2].param3 == -150.0 and got[2].x == LAT + 2


def test_ardupilot_empty_mission_still_reads_home():
    s = server(ARDUPILOT)
    out = s.handle(msg(mavlink.MAVLink_mission_request_list_message(1, 1, 0)), 0.0)
    assert out[0].count == 1
    out = s.handle(msg(mavlink.MAVLink_mission_request_int_message(1, 1, 0, 0)), 0.0)
    assert out[0].get_type() == "MISSION_ITEM_INT" and out[0].x == HOME.x


def test_px4_has_no_home_slot_and_keeps_int_frames():
    s = server(PX4)
    upload(s, [item(0, 22), item(1, 17, p3=80.0)])
    s.handle(msg(mavlink.MAVLink_mission_request_list_message(1, 1, 0)), 0.0)
    got = [s.handle(msg(mavlink.MAVLink_mission_request_int_message(1, 1, i, 0)), 0.0)[0] for i in range(2)]
    assert [(g.command, g.frame) for g in got] == [(22, 6), (17, 6)]
    assert s.handle(msg(mavlink.MAVLink_mission_ack_message(1, 1, 0, 0)), 0.0) == [] and not s.busy


def test_legacy_request_is_answered_with_legacy_item_in_degrees():
    s = server(ARDUPILOT)
    upload(s, mission(2))
    out = s.handle(msg(mavlink.MAVLink_mission_request_message(1, 1, 1, 0)), 0.0)
    assert types(out) == ["MISSION_ITEM"]
    assert out[0].x == pytest.approx((LAT + 1) / 1e7, abs=1e-5) and out[0].frame == 3


def test_legacy_float_mission_item_upload_is_converted_to_1e7():
    s = server(PX4)
    s.handle(count(1), 0.0)
    out = s.handle(msg(mavlink.MAVLink_mission_item_message(1, 1, 0, 3, 16, 0, 1, 0, 0, 0, 0,
                                                            -35.36, 149.16, 50.0, 0)), 0.0)
    assert acks(out) == [0]
    # float32 degrees carry ~1e-5 deg (about 1 m): why MISSION_ITEM was deprecated
    assert abs(s.store[0][0].x - -353600000) < 100 and abs(s.store[0][0].y - 1491600000) < 100


def test_ardupilot_out_of_sequence_item_nacks_but_keeps_the_upload_open():
    s = server(ARDUPILOT)
    s.handle(count(3), 0.0)
    s.handle(item(0), 0.0)
    out = s.handle(item(2), 0.1)                      # skipped 1
    assert acks(out) == [mavlink.MAV_MISSION_INVALID_SEQUENCE] and s.busy
    out = s.handle(item(1), 0.2)                      # the GCS resends the right one
    assert types(out) == ["MISSION_REQUEST"] and out[0].seq == 2
    assert acks(s.handle(item(2), 0.3)) == [0]


def test_ardupilot_duplicate_item_is_nacked_and_transfer_continues():
    s = server(ARDUPILOT)
    s.handle(count(2), 0.0)
    s.handle(item(0), 0.0)
    assert acks(s.handle(item(0), 0.1)) == [mavlink.MAV_MISSION_INVALID_SEQUENCE]
    assert acks(s.handle(item(1), 0.2)) == [0] and len(s.store[0]) == 2


def test_px4_out_of_sequence_and_duplicate_items_are_ignored_then_rerequested():
    s = server(PX4)
    s.handle(count(3), 0.0)
    s.handle(item(0), 0.0)
    assert s.handle(item(2), 0.05) == []              # silently dropped
    assert s.handle(item(0), 0.06) == []              # duplicate dropped too
    assert s.tick(0.2) == []                          # 250 ms not yet over
    out = s.tick(0.31)
    assert types(out) == ["MISSION_REQUEST_INT"] and out[0].seq == 1
    s.handle(item(1), 0.4)
    assert acks(s.handle(item(2), 0.5)) == [0]


def test_px4_duplicate_of_last_item_after_ack_is_acked_again():
    s = server(PX4)
    upload(s, mission(2))
    assert acks(s.handle(item(1), 1.0)) == [0]        # GCS lost our ACK and resent


@pytest.mark.parametrize("p, period_s, give_up_s", [(ARDUPILOT, 1.0, 8.0), (PX4, 0.25, 5.0)])
def test_lost_item_is_rerequested_on_the_personalitys_timer(p, period_s, give_up_s):
    s = server(p)
    s.handle(count(2), 0.0)
    times = []
    t = 0.0
    while t < give_up_s - 0.1:
        t = round(t + 0.01, 2)
        for m in s.tick(t):
            if m.get_type().startswith("MISSION_REQUEST"):
                assert m.seq == 0
                times.append(t)
    gaps = [b - a for a, b in zip([0.0] + times, times)]
    assert gaps and all(period_s < g <= period_s + 0.02 for g in gaps), gaps
    assert s.busy


def test_ardupilot_stalled_upload_gives_up_after_8_s_with_operation_cancelled():
    s = server(ARDUPILOT)
    s.handle(count(2), 0.0)
    s.handle(item(0), 0.5)
    assert acks(s.tick(8.4)) == []                    # 7.9 s since the last item
    out = s.tick(8.6)
    assert acks(out) == [mavlink.MAV_MISSION_OPERATION_CANCELLED] and not s.busy
    assert any(m.get_type() == "STATUSTEXT" and "timeout" in str(m.text) for m in out)


def test_px4_stalled_upload_goes_idle_after_5_s_without_ack():
    s = server(PX4)
    s.handle(count(2), 0.0)
    out = s.tick(5.05)
    assert acks(out) == [] and not s.busy
    assert any(m.get_type() == "STATUSTEXT" for m in out)


def test_ardupilot_cancelled_upload_leaves_first_items_of_old_mission():
    """Measured on ArduPlane: after a 50-item mission, a cancelled 10-item upload left 10 items,
    the first 10 of the old mission (MISSION_COUNT truncates; items are written as they come)."""
    s = server(ARDUPILOT)
    upload(s, mission(50))
    old = list(s.store[0])
    s.handle(count(10), 100.0)
    s.tick(109.0)                                      # nothing sent: cancelled after 8 s
    assert not s.busy and s.count() == 10
    assert s.store[0] == old[:10]


def test_ardupilot_interrupted_upload_mixes_new_and_old_items():
    s = server(ARDUPILOT)
    upload(s, mission(6, command=16))
    s.handle(count(6), 10.0)
    for i in range(3):
        s.handle(item(i, 17, p3=70.0), 10.0)
    s.tick(20.0)
    assert [i.command for i in s.store[0]] == [17, 17, 17, 16, 16, 16]


def test_px4_interrupted_upload_leaves_old_mission_intact():
    s = server(PX4)
    upload(s, mission(6, command=16))
    old = list(s.store[0])
    s.handle(count(4), 10.0)
    for i in range(3):
        s.handle(item(i, 17, p3=70.0), 10.0)
    s.tick(16.0)
    assert s.store[0] == old and not s.busy


def test_no_space_over_capacity():
    for p in (ARDUPILOT, PX4):
        s = server(p, capacity=5)
        assert acks(s.handle(count(6), 0.0)) == [mavlink.MAV_MISSION_NO_SPACE]
        assert not s.busy


def test_px4_refuses_loiter_turns_do_items_in_frame_6_and_terrain_frames():
    for bad, result in ((item(1, 18, p1=2.0, p3=80.0), mavlink.MAV_MISSION_UNSUPPORTED),
                        (item(1, 178, frame=6, p1=0, p2=18.0), mavlink.MAV_MISSION_UNSUPPORTED),
                        (item(1, 16, frame=11), mavlink.MAV_MISSION_UNSUPPORTED_FRAME)):
        s = server(PX4)
        upload(s, mission(2))
        old = list(s.store[0])
        s.handle(count(3), 1.0)
        s.handle(item(0), 1.0)
        out = s.handle(bad, 1.0)
        assert acks(out) == [result] and not s.busy
        assert s.store[0] == old                      # atomic: nothing of the failed upload
    s = server(PX4)
    assert acks(upload(s, [item(0, 16), item(1, 178, frame=2, p1=0, p2=18.0)])) == [0]


def test_ardupilot_accepts_unknown_commands_and_terrain_frames():
    s = server(ARDUPILOT)
    out = upload(s, [item(0), item(1, 31000, frame=6), item(2, 16, frame=11), item(3, 18, p1=2, p3=90.0)])
    assert acks(out) == [0] and len(s.store[0]) == 4


def test_second_uploader_is_denied_on_ardupilot_and_errored_on_px4():
    for p, result in ((ARDUPILOT, mavlink.MAV_MISSION_DENIED), (PX4, mavlink.MAV_MISSION_ERROR)):
        s = server(p)
        s.handle(count(3), 0.0)
        s.handle(item(0), 0.0)
        assert acks(s.handle(count(2, src=OTHER_GCS), 0.1)) == [result]
        assert s.busy and s.transfer.partner == GCS   # the first transfer carries on
        s.handle(item(1), 0.2)
        assert acks(s.handle(item(2), 0.3)) == [0]


def test_ardupilot_denies_download_during_upload():
    s = server(ARDUPILOT)
    s.handle(count(3), 0.0)
    out = s.handle(msg(mavlink.MAVLink_mission_request_list_message(1, 1, 0), OTHER_GCS), 0.1)
    assert acks(out) == [mavlink.MAV_MISSION_DENIED]
    out = s.handle(msg(mavlink.MAVLink_mission_request_int_message(1, 1, 0, 0), OTHER_GCS), 0.1)
    assert acks(out) == [mavlink.MAV_MISSION_DENIED]


def test_px4_ignores_download_request_while_uploading():
    s = server(PX4)
    s.handle(count(3), 0.0)
    out = s.handle(msg(mavlink.MAVLink_mission_request_list_message(1, 1, 0), OTHER_GCS), 0.1)
    assert types(out) == ["STATUSTEXT"] and acks(out) == []


def test_same_gcs_may_restart_an_ardupilot_upload():
    s = server(ARDUPILOT)
    s.handle(count(5), 0.0)
    s.handle(item(0), 0.0)
    out = s.handle(count(2), 0.1)
    assert out[-1].seq == 0
    assert acks(upload(s, mission(2), t=0.2)[-2:]) == [0]


def test_count_zero_and_clear_all():
    s = server(PX4)
    upload(s, mission(3))
    assert acks(s.handle(count(0), 0.0)) == [0] and s.store[0] == []
    upload(s, mission(3))
    out = s.handle(msg(mavlink.MAVLink_mission_clear_all_message(1, 1, 0)), 0.0)
    assert acks(out) == [0] and s.store[0] == []


def test_ardupilot_refuses_clear_while_in_auto():
    s = server(ARDUPILOT, can_clear=lambda: False)
    upload(s, mission(3))
    out = s.handle(msg(mavlink.MAVLink_mission_clear_all_message(1, 1, 0)), 0.0)
    assert acks(out) == [mavlink.MAV_MISSION_ERROR] and len(s.store[0]) == 3


def test_fence_and_rally_are_stored_separately_and_clear_all_255_clears_everything():
    s = server(ARDUPILOT)
    upload(s, mission(3))
    fence = [item(i, 5003, mtype=1, p1=500.0) for i in range(1)]
    rally = [item(i, 5100, mtype=2) for i in range(2)]
    for items, mtype in ((fence, 1), (rally, 2)):
        out = s.handle(count(len(items), mtype), 0.0)
        for it in items:
            out = s.handle(it, 0.0)
        assert acks(out) == [0] and out[0].mission_type == mtype
    assert (len(s.store[0]), len(s.store[1]), len(s.store[2])) == (3, 1, 2)
    out = s.handle(msg(mavlink.MAVLink_mission_request_list_message(1, 1, 2)), 0.0)
    assert out[0].count == 2 and out[0].mission_type == 2
    s.handle(msg(mavlink.MAVLink_mission_clear_all_message(1, 1, 255)), 0.0)
    assert all(s.store[t] == [] for t in (0, 1, 2))


def test_download_beyond_count_is_an_error():
    s = server(ARDUPILOT)
    upload(s, mission(2))
    out = s.handle(msg(mavlink.MAVLink_mission_request_int_message(1, 1, 5, 0)), 0.0)
    assert types(out) == ["MISSION_COUNT", "MISSION_ACK"] and out[1].type == mavlink.MAV_MISSION_ERROR


def test_ardupilot_storage_rounding_follows_ap_mission():
    r = ardupilot_stored
    base = dict(seq=1, frame=6, x=LAT, y=LON, z=100.004)
    assert r(WireItem(command=17, param3=-150.7, **base)).param3 == -150.0
    turns = r(WireItem(command=18, param1=2.6, param3=-333.0, param4=1.0, **base))
    assert (turns.param1, turns.param3, turns.param4) == (2.0, -330.0, 1.0)   # 10 m steps above 255
    t = r(WireItem(command=19, param1=30.0, param3=120.0, **base))
    assert (t.param1, t.param3) == (30.0, 1.0)      # "no room for radius": only the sign survives
    assert r(WireItem(command=16, param1=5.0, param2=300.0, **base)).param2 == 255.0
    assert r(WireItem(command=16, **base)).z == 100.0 and r(WireItem(command=16, **base)).frame == 3
    speed = r(WireItem(command=178, frame=2, param1=0, param2=18.5, **{k: v for k, v in base.items() if k != "frame"}))
    assert speed.param2 == 18.5 and speed.frame == 0


def test_px4_modes_encode_main_and_sub_mode():
    assert PX4.custom_mode("AUTO") == px4_custom_mode(4, 4) == 0x04040000
    assert PX4.mode_from_custom(0x03040000) == "LOITER"
    assert PX4.mode_from_command(1, 4, 5) == "RTL"
    assert ARDUPILOT.custom_mode("AUTO") == 10 and ARDUPILOT.custom_mode("GUIDED") == 15
    assert ARDUPILOT.mode_from_command(1, 12, 0) == "LOITER"
    assert ARDUPILOT.mode_from_command(0, 12, 0) is None    # custom-mode flag missing


def test_nan_params_rejected_where_ardupilot_rejects_them():
    s = server(ARDUPILOT)
    s.handle(count(2), 0.0)
    s.handle(item(0, p4=math.nan), 0.0)               # NAV_WAYPOINT p4 may be NaN
    out = s.handle(item(1, 17, p3=math.nan), 0.0)
    assert acks(out) == [mavlink.MAV_MISSION_INVALID_PARAM3] and not s.busy


def test_gcs_cancel_stops_a_px4_upload_but_not_an_ardupilot_one():
    cancel = msg(mavlink.MAVLink_mission_ack_message(1, 1, mavlink.MAV_MISSION_OPERATION_CANCELLED, 0))
    s = server(PX4)
    upload(s, mission(3))
    old = list(s.store[0])
    s.handle(count(5), 1.0)
    s.handle(item(0, 17), 1.0)
    assert s.handle(cancel, 1.1) == [] and not s.busy
    assert s.store[0] == old and s.tick(2.0) == []          # no more requests
    s = server(ARDUPILOT)
    s.handle(count(5), 1.0)
    s.handle(item(0), 1.0)
    s.handle(cancel, 1.1)
    assert s.busy                                           # ArduPilot has no explicit cancel
    assert types(s.tick(2.2)) == ["MISSION_REQUEST"]
    assert acks(s.tick(9.2)) == [mavlink.MAV_MISSION_OPERATION_CANCELLED]


def test_px4_switches_to_legacy_request_when_the_gcs_says_unsupported():
    s = server(PX4)
    s.handle(count(2), 0.0)
    out = s.handle(msg(mavlink.MAVLink_mission_ack_message(1, 1, mavlink.MAV_MISSION_UNSUPPORTED, 0)), 0.1)
    assert types(out) == ["MISSION_REQUEST"] and out[0].seq == 0
