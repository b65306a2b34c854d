"""Fake vehicles over real loopback UDP with raw pymavlink clients: identity, commands,
telemetry, the mission protocol on the wire, link faults, signing, reboot and persistence."""

from __future__ import annotations

import hashlib
import json
import math
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from sim_helpers import CMAC, Gcs, loiter_mission, px4_landing

from convoy_mav.sim.fleet import Fleet

pytestmark = pytest.mark.timeout(60)


@pytest.mark.parametrize("autopilot, ap_type, manual, auto", [
    ("ardupilot", 3, 0, 10), ("px4", 12, 0x00010000, 0x04040000)])
def test_heartbeat_identity_modes_and_armed_bit(autopilot, ap_type, manual, auto):
    with Fleet(count=2, autopilot=autopilot, sysid_base=7, airborne=False) as fleet, \
            Gcs(fleet.endpoints[1]) as gcs:
        hb = gcs.wait_heartbeat(sysid=8)
        assert hb is not None and hb.get_srcComponent() == 1
        assert (hb.type, hb.autopilot, hb.custom_mode) == (mavlink.MAV_TYPE_FIXED_WING, ap_type, manual)
        assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        lat, lon, _ = CMAC
        ack = gcs.upload(8, loiter_mission(autopilot, lat, lon, radius_m=120.0, takeoff=True))
        assert ack is not None and ack.type == 0
        assert gcs.command_long(8, 400, 1).result == mavlink.MAV_RESULT_ACCEPTED
        if autopilot == "px4":
            ack = gcs.command_long(8, 176, 1, 4, 4)              # base flag, main AUTO, sub MISSION
        else:
            ack = gcs.command_long(8, 176, 1, 10)                # custom mode AUTO
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        hb = gcs.recv("HEARTBEAT", cond=lambda m: m.custom_mode == auto, sysid=8)
        assert hb is not None and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        assert fleet.vehicles[1].aircraft.mode == "AUTO"
        assert fleet.vehicles[0].aircraft.mode == "MANUAL"      # the other vehicle untouched


def test_commands_ack_and_take_effect():
    with Fleet(count=1, autopilot="ardupilot", airborne=True) as fleet, Gcs(fleet.endpoints[0]) as gcs:
        assert gcs.wait_heartbeat(sysid=1) is not None
        lat, lon, _ = CMAC
        assert gcs.upload(1, loiter_mission("ardupilot", lat, lon, radius_m=150.0)
                          + [dict(command=16, frame=6, x=int(lat * 1e7) + 5000, y=int(lon * 1e7), z=100.0)]).type == 0
        assert gcs.command_long(1, 300, 0, 0).result == mavlink.MAV_RESULT_ACCEPTED  # MISSION_START
        assert fleet.vehicles[0].aircraft.mode == "AUTO"
        # MISSION_SET_CURRENT: success is a MISSION_CURRENT broadcast
        gcs.mav.mission_set_current_send(1, 1, 2)
        assert gcs.recv("MISSION_CURRENT", cond=lambda m: m.seq == 2, sysid=1) is not None
        ack = gcs.command_long(1, 224, 1)                        # DO_SET_MISSION_CURRENT
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert gcs.recv("MISSION_CURRENT", cond=lambda m: m.seq == 1, sysid=1) is not None
        # DO_CHANGE_SPEED: ArduPlane accepts airspeed only within AIRSPEED_MIN..MAX
        assert gcs.command_long(1, 178, 0, 25.0, -1).result == mavlink.MAV_RESULT_ACCEPTED
        assert gcs.command_long(1, 178, 0, 80.0, -1).result == mavlink.MAV_RESULT_FAILED
        # DO_REPOSITION: COMMAND_INT only on ArduPlane, with the change-mode flag
        tx, ty = int(round((lat + 0.003) * 1e7)), int(round(lon * 1e7))
        assert gcs.command_long(1, 192, -1, 1, 200, 0, lat + 0.003, lon, 120).result == mavlink.MAV_RESULT_UNSUPPORTED
        ack = gcs.command_int(1, 192, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, -1, 1, 200.0, 0.0, tx, ty, 120.0)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        hb = gcs.recv("HEARTBEAT", cond=lambda m: m.custom_mode == 15, sysid=1)
        assert hb is not None
        centre = fleet.vehicles[0].call(lambda v: v.aircraft.loiter_center_enu_m)
        assert centre is not None and centre[1] == pytest.approx(0.003 * 111_000 + (lat - CMAC[0]) * 111_000, rel=0.02)
        # REQUEST_MESSAGE HOME_POSITION
        gcs.mav.command_long_send(1, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0)
        home = gcs.recv("HOME_POSITION", sysid=1)
        assert home is not None and (home.latitude, home.longitude) == (round(lat * 1e7), round(lon * 1e7))
        assert gcs.command_long(1, 31999).result == mavlink.MAV_RESULT_UNSUPPORTED
        # disarm in flight is refused (both autopilots)
        assert gcs.command_long(1, 400, 0).result == mavlink.MAV_RESULT_FAILED


def test_set_mode_message_and_params():
    with Fleet(count=1, autopilot="ardupilot", airborne=True) as fleet, Gcs(fleet.endpoints[0]) as gcs:
        assert gcs.wait_heartbeat(sysid=1) is not None
        gcs.mav.set_mode_send(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 11)   # RTL
        ack = gcs.recv("COMMAND_ACK", cond=lambda m: m.command == 11, sysid=1)
        assert ack is not None and ack.result == 0 and fleet.vehicles[0].aircraft.mode == "RTL"
        gcs.mav.param_request_read_send(1, 1, b"WP_LOITER_RAD", -1)
        pv = gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "WP_LOITER_RAD", sysid=1)
        assert pv is not None and pv.param_value == 60.0
        gcs.mav.param_set_send(1, 1, b"WP_LOITER_RAD", 85.0, mavlink.MAV_PARAM_TYPE_REAL32)
        pv = gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "WP_LOITER_RAD", sysid=1)
        assert pv.param_value == 85.0 and fleet.vehicles[0].aircraft.params["WP_LOITER_RAD"] == 85.0


def test_telemetry_streams_at_wall_rates_with_sim_time_boot_ms():
    with Fleet(count=1, autopilot="px4", airborne=True, speedup=10.0) as fleet, Gcs(fleet.endpoints[0]) as gcs:
        assert gcs.wait_heartbeat(sysid=1) is not None
        t0 = time.monotonic()
        msgs = gcs.drain(2.5)
        wall = time.monotonic() - t0
        by = {}
        for m in msgs:
            by.setdefault(m.get_type(), []).append(m)
        for name, hz in (("GLOBAL_POSITION_INT", 5), ("ATTITUDE", 10), ("VFR_HUD", 4), ("HEARTBEAT", 1),
                         ("SYS_STATUS", 1), ("MISSION_CURRENT", 1), ("SYSTEM_TIME", 1)):
            n = len(by.get(name, []))
            assert 0.8 * hz * wall - 1.5 <= n <= 1.2 * hz * wall + 1.5, (name, n)
        gpi = by["GLOBAL_POSITION_INT"]
        sim_ms = gpi[-1].time_boot_ms - gpi[0].time_boot_ms
        wall_ms = (len(gpi) - 1) * 200
        assert sim_ms == pytest.approx(10.0 * wall_ms, rel=0.25)   # time_boot_ms is simulated time
        assert gpi[-1].relative_alt == pytest.approx(100_000, abs=15_000)
        assert math.hypot(gpi[-1].vx, gpi[-1].vy) > 1000           # flying (cm/s)


def test_lost_request_is_rerequested_over_the_wire():
    for autopilot, period in (("ardupilot", 1.0), ("px4", 0.25)):
        with Fleet(count=1, autopilot=autopilot) as fleet, Gcs(fleet.endpoints[0]) as gcs:
            assert gcs.wait_heartbeat(sysid=1) is not None
            gcs.mav.mission_count_send(1, 1, 2, 0)
            first = gcs.recv(["MISSION_REQUEST", "MISSION_REQUEST_INT"], sysid=1)
            t0 = time.monotonic()
            again = gcs.recv(["MISSION_REQUEST", "MISSION_REQUEST_INT"], sysid=1)   # we "lost" the first
            gap = time.monotonic() - t0
            assert first.seq == again.seq == 0
            assert period * 0.8 < gap < period + 0.3, (autopilot, gap)
            for seq in (0, 1):
                gcs.send_item(1, dict(command=16, x=-353600000, y=1491600000, z=50.0), seq)
                if seq == 0:
                    assert gcs.recv(["MISSION_REQUEST", "MISSION_REQUEST_INT"], sysid=1,
                                    cond=lambda m: m.seq == 1) is not None
            assert gcs.recv("MISSION_ACK", sysid=1).type == 0


def test_upload_survives_loss_duplication_and_reordering():
    lat, lon, _ = CMAC
    items = [dict(command=16, frame=0, x=0, y=0, z=0.0)] + [
        dict(command=16, x=int(round((lat + 0.001 * i) * 1e7)), y=int(round(lon * 1e7)), z=100.0 + i)
        for i in range(1, 13)]
    with Fleet(count=1, autopilot="ardupilot", loss=0.15, duplicate=0.2, reorder=0.2, latency_s=0.005,
               seed=3) as fleet, Gcs(fleet.endpoints[0]) as gcs:
        assert gcs.wait_heartbeat(sysid=1, timeout=10) is not None
        ack = gcs.upload(1, items, timeout=30.0)
        assert ack is None or ack.type == 0      # None: the final ACK was lost (ArduPilot won't repeat it)
        got = None
        for _ in range(5):                       # so a ground station verifies by reading back
            got = gcs.download(1, timeout=10.0)
            if got is not None:
                break
        assert got is not None and [(m.x, m.y, round(m.z, 2)) for m in got[1:]] == \
            [(it["x"], it["y"], it["z"]) for it in items[1:]]
        port = fleet.vehicles[0]._port
        assert port.inbound.lost + port.outbound.lost > 0
        assert port.inbound.duplicated + port.outbound.duplicated > 0
        assert port.inbound.reordered + port.outbound.reordered > 0


def test_link_drop_and_reconnect():
    with Fleet(count=1) as fleet, Gcs(fleet.endpoints[0]) as gcs:
        assert gcs.wait_heartbeat(sysid=1) is not None
        gcs.drain(0.3)
        fleet.vehicles[0].drop_link(1.5)
        t0 = time.monotonic()
        # what the vehicle sent before the drop may still sit in our socket buffer: read it off
        gcs.drain(0.1)
        gcs.hello()
        silent = gcs.drain(1.1)
        assert silent == []
        hb = gcs.wait_heartbeat(sysid=1, timeout=3.0)
        assert hb is not None and time.monotonic() - t0 >= 1.4


def test_shared_port_routes_by_system_id():
    with Fleet(count=3, shared_port=True, sysid_base=11) as fleet, Gcs(fleet.endpoints[0]) as gcs:
        assert len(set(fleet.endpoints)) == 1
        seen = {m.get_srcSystem() for m in gcs.drain(1.5) if m.get_type() == "HEARTBEAT"} if \
            gcs.wait_heartbeat() else set()
        assert seen == {11, 12, 13}
        gcs.mav.mission_count_send(12, 1, 1, 0)
        req = gcs.recv(["MISSION_REQUEST"], timeout=2.0)
        assert req.get_srcSystem() == 12
        gcs.send_item(12, dict(command=16, frame=0), 0)
        assert gcs.recv("MISSION_ACK", sysid=12).type == 0
        assert [len(v.mission) for v in fleet.vehicles] == [1, 1, 1]  # home slot only ...
        assert fleet.vehicles[1].vehicle.protocol.store[0] and not fleet.vehicles[0].vehicle.protocol.store[0]


def test_signing_right_key_works_wrong_or_unsigned_ignored():
    key = hashlib.sha256(b"convoy secret").digest()
    with Fleet(count=1, signing_key="convoy secret") as fleet:
        v = fleet.vehicles[0]
        with Gcs(fleet.endpoints[0]) as unsigned:
            hb = unsigned.wait_heartbeat(sysid=1)
            assert hb is not None and hb.get_signed() is False   # pymavlink without a key: not checked
            assert unsigned.command_long(1, 400, 1, timeout=1.0) is None
            assert v.aircraft.armed is False and v.vehicle.rejected_count > 0
        with Gcs(fleet.endpoints[0], key=hashlib.sha256(b"wrong").digest()) as wrong:
            wrong.hello()
            assert wrong.command_long(1, 400, 1, timeout=1.0) is None
            assert v.aircraft.armed is False
        with Gcs(fleet.endpoints[0], key=key) as signed:
            hb = signed.wait_heartbeat(sysid=1)
            assert hb is not None and hb.get_signed()               # the vehicle signs everything
            assert signed.command_long(1, 400, 1).result == mavlink.MAV_RESULT_ACCEPTED
            assert v.aircraft.armed is True
    with Fleet(count=1) as fleet, Gcs(fleet.endpoints[0], key=key, allow_unsigned=True) as signed:
        # no key on the vehicle: it accepts signed packets too, and replies unsigned
        hb = signed.wait_heartbeat(sysid=1)
        assert hb is not None and not hb.get_signed()
        assert signed.command_long(1, 400, 1).result == mavlink.MAV_RESULT_ACCEPTED


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_reboot_keeps_mission_and_params(tmp_path, autopilot):
    lat, lon, _ = CMAC
    items = loiter_mission(autopilot, lat, lon, radius_m=-130.0, takeoff=True)
    with Fleet(count=1, autopilot=autopilot, state_dir=tmp_path) as fleet, Gcs(fleet.endpoints[0]) as gcs:
        assert gcs.wait_heartbeat(sysid=1) is not None
        assert gcs.upload(1, items).type == 0
        before = gcs.download(1)
        name = b"WP_LOITER_RAD" if autopilot == "ardupilot" else b"NAV_LOITER_RAD"
        gcs.mav.param_set_send(1, 1, name, 77.0, mavlink.MAV_PARAM_TYPE_REAL32)
        assert gcs.recv("PARAM_VALUE", sysid=1).param_value == 77.0
        state = json.loads((tmp_path / "vehicle-1.json").read_text())
        assert len(state["missions"]["0"]) == len(items)
        assert gcs.command_long(1, 246, 1).result == mavlink.MAV_RESULT_ACCEPTED
        gcs.drain(0.3)
        assert gcs.drain(0.8) == []                                  # rebooting: silent
        assert gcs.wait_heartbeat(sysid=1, timeout=5.0) is not None
        after = gcs.download(1)
        assert [(m.command, m.frame, m.x, m.y, m.z, m.param3) for m in after] == \
            [(m.command, m.frame, m.x, m.y, m.z, m.param3) for m in before]
        assert fleet.vehicles[0].params[name.decode()] == 77.0
    # a new process with the same state dir boots with the same mission
    with Fleet(count=1, autopilot=autopilot, state_dir=tmp_path) as fleet:
        assert len(fleet.vehicles[0].mission) == len(before)
        assert fleet.vehicles[0].params[name.decode()] == 77.0


def test_lockstep_time_only_moves_on_advance():
    with Fleet(count=2, lockstep=True, airborne=True) as fleet:
        t0 = [v.aircraft.time_s for v in fleet.vehicles]
        time.sleep(0.3)
        assert [v.aircraft.time_s for v in fleet.vehicles] == t0
        fleet.advance(12.5)
        assert [v.aircraft.time_s - t for v, t in zip(fleet.vehicles, t0)] == pytest.approx([12.5, 12.5], abs=0.03)


def test_ardupilot_handles_one_exchange_per_50_hz_tick():
    """Measured on ArduPlane SITL: an n-item upload takes about (n+1) x 20 ms over loopback."""
    items = [dict(command=16, frame=0)] + [dict(command=16, x=-353600000 + i, y=1491600000, z=50.0)
                                           for i in range(1, 10)]
    took = {}
    for autopilot in ("ardupilot", "px4"):
        with Fleet(count=1, autopilot=autopilot) as fleet, Gcs(fleet.endpoints[0]) as gcs:
            assert gcs.wait_heartbeat(sysid=1) is not None
            t0 = time.monotonic()
            assert gcs.upload(1, items).type == 0
            took[autopilot] = time.monotonic() - t0
    assert 0.15 < took["ardupilot"] < 0.40, took          # 10 items: ~0.22 s on the real one
    assert took["px4"] < took["ardupilot"] / 2, took


def test_tlog_of_what_each_vehicle_sent_reads_back_with_pymavlink(tmp_path):
    from pymavlink import mavutil

    with Fleet(count=2, tlog_dir=tmp_path, airborne=True, speedup=5.0) as fleet, \
            Gcs(fleet.endpoints[1]) as gcs:
        assert gcs.wait_heartbeat(sysid=2) is not None
        gcs.drain(1.0)
    # a flight record: everything the vehicle put out, whether or not a GCS was listening
    assert (tmp_path / "vehicle-1.tlog").stat().st_size > 0
    log = mavutil.mavlink_connection(str(tmp_path / "vehicle-2.tlog"))
    seen = {}
    stamps = []
    while (m := log.recv_match()) is not None:
        seen[m.get_type()] = seen.get(m.get_type(), 0) + 1
        if m.get_type() == "GLOBAL_POSITION_INT":
            stamps.append((m._timestamp, m.time_boot_ms / 1000.0))
    log.close()
    assert seen.get("HEARTBEAT", 0) >= 1 and seen.get("GLOBAL_POSITION_INT", 0) >= 4
    # record timestamps follow simulated time
    assert stamps[-1][0] - stamps[0][0] == pytest.approx(stamps[-1][1] - stamps[0][1], abs=0.2)


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_mission_progress_reported_with_item_reached_and_mission_current(autopilot):
    lat, lon, _ = CMAC
    x, y = int(round(lat * 1e7)), int(round(lon * 1e7))
    items = [dict(command=16, frame=0, x=x, y=y)] if autopilot == "ardupilot" else []
    first = len(items)
    items += [dict(command=22, frame=6, param1=10.0, x=x if autopilot == "px4" else 0,
                   y=y if autopilot == "px4" else 0, z=40.0),
              dict(command=16, frame=6, x=x + 40000, y=y, z=60.0),        # ~445 m north
              dict(command=17, frame=6, param3=120.0, x=x + 40000, y=y + 30000, z=60.0)]
    if autopilot == "px4":
        items += px4_landing(lat, lon)
    with Fleet(count=1, autopilot=autopilot, speedup=25.0) as fleet, Gcs(fleet.endpoints[0]) as gcs:
        assert gcs.wait_heartbeat(sysid=1) is not None
        assert gcs.upload(1, items).type == 0
        assert gcs.command_long(1, 400, 1).result == 0
        assert gcs.command_long(1, 300, 0, 0).result == 0
        reached, current = [], []
        end = time.monotonic() + 20.0
        while time.monotonic() < end and not (first + 1 in reached and first + 2 in current):
            m = gcs.recv(["MISSION_ITEM_REACHED", "MISSION_CURRENT"], timeout=1.0, sysid=1)
            if m is None:
                continue
            (reached if m.get_type() == "MISSION_ITEM_REACHED" else current).append(m.seq)
        assert reached[:1] == [first] and first + 1 in reached, reached   # take-off, then the waypoint
        assert {first, first + 1, first + 2} <= set(current)
        total = gcs.recv("MISSION_CURRENT", sysid=1).total
        # ArduPilot's total excludes its home slot; PX4's counts the landing after the loiter
        assert total == (3 if autopilot == "ardupilot" else 5)



def test_request_data_stream_sets_legacy_stream_rates():
    with Fleet(count=1, airborne=True) as fleet, Gcs(fleet.endpoints[0]) as gcs:
        assert gcs.wait_heartbeat(sysid=1) is not None
        gcs.mav.request_data_stream_send(1, 1, mavlink.MAV_DATA_STREAM_ALL, 2, 1)     # 2 Hz, as MAVProxy
        gcs.mav.request_data_stream_send(1, 1, mavlink.MAV_DATA_STREAM_EXTRA1, 0, 0)  # ATTITUDE off
        gcs.drain(0.5)
        msgs = gcs.drain(2.0)
        n = {k: sum(1 for m in msgs if m.get_type() == k) for k in ("GLOBAL_POSITION_INT", "ATTITUDE")}
        assert 3 <= n["GLOBAL_POSITION_INT"] <= 5 and n["ATTITUDE"] == 0, n
