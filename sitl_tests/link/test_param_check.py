"""The parameter check reads what it needs in one go, every vehicle at once, and decides that a
vehicle lacks a parameter from its silence while it answers others (ArduPilot answers nothing
for a name it does not have: GCS_Param.cpp param_io_timer), not by waiting out a timeout; a
lossy link still gets every parameter the vehicle has. Real MAVLink over loopback to the fake
vehicles, which answer PARAM_REQUEST_READ as ArduPilot does."""

from __future__ import annotations

import time

import pytest

from convoy_mav.cli import main
from convoy_mav.link.backends import PymavlinkBackend
from convoy_mav.link.connection import GroundStation
from convoy_mav.link.errors import PrecheckError
from convoy_mav.link.ready import wait_ready
from convoy_mav.link.vehicle_params import (ARDUPILOT_PARAMS, OPTIONAL_PARAMS, ROUNDS_MIN, ParamReadStats,
                                            read_params, rounds_needed)
from convoy_mav.sim.fleet import Fleet
from link_peers import held, make_plan_dir

PRESENT_ON_THE_FAKE = ("NAVL1_LIM_BANK", "NAVL1_PERIOD", "SIM_PITOT_SITL", "SIM_EARTH_SITL", "ROLL_LIMIT_DEG",
                       "RLL2SRV_TCONST")


@pytest.mark.timeout(60)
def test_a_missing_optional_parameter_is_decided_from_the_round_trip_not_a_timeout():
    # the fake is not ArduPilot's SITL: it has no SIM_SPEEDUP, and no RTL_AUTOLAND unless a test sets it
    with Fleet(count=1, params={"NAVL1_PERIOD": 17.0}) as fleet, GroundStation(fleet.endpoints) as gs:
        link, info = gs.require([1], timeout_s=5.0)[1]
        stats = ParamReadStats()
        got = read_params(link, 1, info.compid, ARDUPILOT_PARAMS, optional=OPTIONAL_PARAMS, timeout_s=60.0,
                          stats=stats)
        assert got["SIM_SPEEDUP"] is None and got["RTL_AUTOLAND"] is None and got["NAVL1_PERIOD"] == 17.0
        assert all(got[n] is not None for n in PRESENT_ON_THE_FAKE)
        assert stats.absent == ("SIM_SPEEDUP", "RTL_AUTOLAND")
        # asked in ROUNDS_MIN rounds in which the vehicle answered the others, each closed a few
        # of the link's round trips after it was sent: a small part of the 60 s timeout
        assert stats.rounds == ROUNDS_MIN
        assert stats.round_trip_s is not None and stats.grace_s is not None
        assert stats.elapsed_s < ROUNDS_MIN * stats.grace_s + 1.0 < 60.0


def test_rounds_needed_grow_with_the_loss_seen():
    assert rounds_needed(0, 20) == ROUNDS_MIN
    assert rounds_needed(7, 20) > ROUNDS_MIN           # 35 % of the witnesses' answers lost
    assert rounds_needed(20, 20) == rounds_needed(100, 100)   # capped


@pytest.mark.timeout(60)
def test_a_required_parameter_the_vehicle_lacks_is_one_line_naming_it(tmp_path, capsys):
    plan = make_plan_dir(tmp_path / "plan", [("uav1", 1)], "ardupilot")
    with Fleet(count=1) as fleet:
        before = held(fleet.vehicles[0])
        # firmware without it (the fake's flight model falls back to 0, the default)
        fleet.vehicles[0].call(lambda v: v.params.pop("NAVL1_LIM_BANK"))
        t0 = time.monotonic()
        rc = main(["upload", str(plan), "--connect", fleet.endpoints[0]])
        took = time.monotonic() - t0
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1, err
        assert err[0].startswith("convoy-mav upload: error: sysid 1: parameter NAVL1_LIM_BANK not read: "
                                 "the vehicle answered for others but not for it"), err
        assert took < 5.0          # decided from its silence, not the 5 s timeout
        assert held(fleet.vehicles[0]) == before


@pytest.mark.timeout(120)
def test_a_lossy_link_still_reads_every_parameter_the_vehicle_has():
    with Fleet(count=1, loss=0.3, duplicate=0.05, reorder=0.05, seed=21) as fleet, \
            GroundStation(fleet.endpoints) as gs:
        link, info = gs.require([1], timeout_s=10.0)[1]
        retried = 0
        for _ in range(12):
            stats = ParamReadStats()
            got = read_params(link, 1, info.compid, ARDUPILOT_PARAMS, optional=OPTIONAL_PARAMS, stats=stats)
            assert [n for n in PRESENT_ON_THE_FAKE if got[n] is None] == []
            assert got["SIM_SPEEDUP"] is None
            retried += stats.rounds > ROUNDS_MIN
        assert retried > 0          # the loss was seen and more rounds asked for


@pytest.mark.timeout(60)
def test_a_dead_link_is_a_timeout_naming_the_parameter():
    with Fleet(count=1) as fleet, GroundStation(fleet.endpoints) as gs:
        link, info = gs.require([1], timeout_s=5.0)[1]
        fleet.vehicles[0].drop_link(10.0)
        t0 = time.monotonic()
        with pytest.raises(PrecheckError, match=r"^sysid 1: parameter NAVL1_LIM_BANK not read within 1.5 s"):
            read_params(link, 1, info.compid, ARDUPILOT_PARAMS, optional=OPTIONAL_PARAMS, timeout_s=1.5)
        assert time.monotonic() - t0 >= 1.5       # silence all round is the link, not the vehicle


@pytest.mark.timeout(90)
def test_twenty_vehicles_checked_at_once(tmp_path):
    names = [(f"uav{i}", i) for i in range(1, 21)]
    plan = make_plan_dir(tmp_path / "plan", names, "ardupilot", n_items=4,
                         extra={"navl1_period_s": 15.0, "navl1_lim_bank_deg": 0.0, "sitl_pitot": False})
    with Fleet(count=20) as fleet:
        rc = main(["upload", str(plan), *sum((["--connect", e] for e in fleet.endpoints), [])])
        assert rc == 0
        assert all(len(held(v)) == 4 for v in fleet.vehicles)


@pytest.mark.timeout(60)
def test_upload_and_dryrun_wait_through_one_readiness_wait(capsys):
    """upload's home wait is link.ready.wait_ready (need "home") over the backend's vehicles;
    dryrun --connect's is the same function (need "arm") over links."""
    import io

    with Fleet(count=1, boot_s=8.0) as fleet, PymavlinkBackend(fleet.endpoints) as be:
        v = be.vehicles([1], timeout_s=5.0)[1]
        out = io.StringIO()
        s = wait_ready({"uav1": v}, need="home", timeout_s=0.3, raise_on_timeout=False, out=out)["uav1"]
        assert not s.home and s.gps_note() in ("no GPS fix yet", "no HOME_POSITION answer yet")
        assert out.getvalue() == "uav1: waiting for a GPS fix (no home position yet)\n"
        s = wait_ready({"uav1": v}, need="home", timeout_s=20.0)["uav1"]
        assert s.home and v.home() is not None
        link = v.link
        states = wait_ready({"uav1": (link, 1, v.info.compid)}, need="arm", timeout_s=20.0)
        assert states["uav1"].ready


@pytest.mark.timeout(60)
def test_discovery_asks_for_the_heartbeat_instead_of_waiting_for_it():
    with Fleet(count=1) as fleet:
        with GroundStation(fleet.endpoints) as gs:
            link, info = gs.require([1], timeout_s=5.0)[1]
            # the vehicle now beats every 30 s (MAV_CMD_SET_MESSAGE_INTERVAL, as ArduPilot honours it)
            link.send(lambda mav: mav.command_long_send(1, info.compid, 511, 0, 0, 30e6, 0, 0, 0, 0, 0))
            time.sleep(0.3)
        with GroundStation(fleet.endpoints) as gs:
            t0 = time.monotonic()
            gs.require([1], timeout_s=3.0)       # VehicleNotFoundError if it waited for the beat
            assert time.monotonic() - t0 < 3.0


@pytest.mark.timeout(120)
def test_the_command_bench_times_the_whole_upload_process():
    from convoy_mav.link.bench import command_target

    lines, _met = command_target(counts=(1,), repeats=1, n=5, param_check_off=False)
    text = "\n".join(lines)
    assert "interpreter + imports" in text
    row = next(ln for ln in lines if "1 vehicle  param check on" in ln)
    assert "failed 0" in row and "target <= 1 s" in row        # met or MISSED: speed is the bench's to judge
