"""The fake ArduPlane against flights of the real one (ArduPilot SITL, sitl_tests/data/arduplane).

Each recorded flight is flown again, same missions (its plan.json and .waypoints) and same start
(`dryrun --start common`), on the fake vehicles set up like the SITL (lab.arduplane.
SITL_LIKE_PARAMS: the SITL's airspeed artifact and plane.parm values). Both flights are then read
with the same code and compared, event by event, against stated tolerances. Times count from the
vehicle's acknowledgement of DO_SET_MODE AUTO (the common start), in vehicle seconds.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from convoy_mav.dryrun.run import DryRunOptions, run_dryrun
from convoy_mav.dryrun.track import circle_stats, roll_start_s
from convoy_mav.formats.tlog import read_tlog
from convoy_mav.lab.arduplane import SITL_LIKE_PARAMS
from convoy_mav.lab.events import read_events

DATA = Path(__file__).resolve().parents[1] / "data" / "arduplane"
FLIGHTS = ("default-common", "single-field0", "single-field1500", "single-field2500")
MAV_CMD_DO_SET_MODE = 176

# Tolerances, seconds / metres. Event times are stamped with the vehicle clock of the telemetry
# around them (GLOBAL_POSITION_INT at 5 Hz), so +-0.2 s is measurement alone.
TAKEOFF_TOL_S = 0.5           # take-off complete (item 2 reached: see sim.aircraft)
ROLL_START_TOL_S = 0.5        # take-off roll begins after the AUTO acknowledgement
# arrival at the staging loiter (the waypoint before it reached); measured <= 0.6 s. It was
# 0.4-0.9 s, the fake always late, while the fake shed its take-off overspeed in 4 s where SITL's
# TECS keeps ~1 m/s of it through 15 s of climb (kinematics speed_tau_climb_s)
STAGING_ARRIVE_TOL_S = 1.0
# staging loiter left (LOITER_TURNS reached); measured <= 0.6 s. It was 1.28 s at 2,500 m
# there while the fake's turn efficiency did not fall with the airspeed: its staging circle
# was 2 m wider than SITL's at 28.5 m/s, its lap 1 % longer (planner.loiter.turn_efficiency_at)
STAGING_EXIT_TOL_S = 1.25
JOIN_TOL_S = 1.0              # join waypoint reached; measured <= 0.46 s (0.6-1.0 s before the climb pace)
FIRST_ENTRY_TOL_S = 1.0       # first time inside the convoy disk; measured <= 0.4 s (was <= 1.0 s)
# flown radius of the protection loiter; measured <= 0.07 m (2.1 m at 2,500 m before the above)
RADIUS_TOL_M = {"default-common": 0.5, "single-field0": 0.5, "single-field1500": 0.5, "single-field2500": 0.5}


def _flight(path: Path, plan: dict) -> dict[int, dict]:
    """Per sysid: events after the AUTO ack, roll start, first entry and flown circle."""
    events = read_events(path)
    t0 = {sid: ev.ack_s(MAV_CMD_DO_SET_MODE) for sid, ev in events.items()}
    tracks = read_tlog(path)
    out = {}
    for ac in plan["aircraft"]:
        s = int(ac["sysid"])
        tr = tracks[s]
        t = tr.time_s - t0[s]
        e, n = tr.enu_m(plan["convoy_lat_deg"], plan["convoy_lon_deg"])
        gs = np.array(tr.groundspeed_mps)
        # the 2 m/s crossing, interpolated between the 5 Hz samples (not the first sample past it:
        # that alone moved the fake's roll start 0.2 s from run to run)
        roll_s = roll_start_s(t, gs, after_s=0.0)
        inside = np.nonzero((t >= 0) & (np.hypot(e, n) <= plan["sensor_radius_m"]))[0]
        late = t >= t[-1] - 3 * float(plan["missions"]["lap_s"])      # the last three laps
        circ = circle_stats(e[late] - ac["center_e_m"], n[late] - ac["center_n_m"])
        out[s] = {"reached": events[s].reached_after_s(t0[s]), "roll_s": roll_s,
                  "first_entry_s": float(t[inside[0]]) if len(inside) else None,
                  "radius_m": circ.mean_radius_m, "direction": circ.direction, "end_s": float(t[-1])}
    return out


@pytest.fixture(scope="module", params=FLIGHTS)
def flown(request, tmp_path_factory):
    """(name, plan.json, real flight, fake flight) for one recorded flight."""
    name = request.param
    src = DATA / name
    plan = json.loads((src / "plan.json").read_text())
    real = _flight(src / "telemetry.tlog", plan)
    laps = 6.0 if plan["n_aircraft"] == 1 else 4.0        # as recorded (lab.record)
    out = tmp_path_factory.mktemp(name) / "fake"
    # 10x: the fake steps its flight in wall-clock ticks; slower keeps event times sharp
    # SIM_ORIGIN_S 0: the recorded SITL had its GPS origin (the field elevation its baro and
    # EAS2TAS read) long before it was armed; the ground's start, now quicker than the fake's
    # 20 s GPS origin, armed the fake before it, at sea level (138 m circles at 1,500/2,500 m)
    rep = run_dryrun(src, out, DryRunOptions(start="common", laps=laps, speedup=10.0,
                                                     sim_params=dict(SITL_LIKE_PARAMS, SIM_ORIGIN_S=0.0)),
                     log=lambda *a, **k: None)
    assert all(u["status"] == "verified" for u in rep["upload"]), rep["upload"]
    fake = _flight(out / "telemetry.tlog", plan)
    return name, plan, real, fake


def test_fixture_is_a_real_arduplane_flight(flown):
    name, plan, real, _fake = flown
    assert set(real) == {int(a["sysid"]) for a in plan["aircraft"]}
    for s, f in real.items():
        # a whole flight: take-off, staging, join, then at least three laps on the circle
        assert {2, 3, 4, 5} <= set(f["reached"]), (name, s, f["reached"])
        assert f["end_s"] - f["reached"][5] > 3 * plan["missions"]["lap_s"]


def test_takeoff_roll_and_climb_out_match(flown):
    name, _plan, real, fake = flown
    for s in real:
        assert abs(fake[s]["roll_s"] - real[s]["roll_s"]) <= ROLL_START_TOL_S, (name, s)
        # the take-off item and the DO_CHANGE_SPEED after it are reported together, as item 2
        assert 1 not in fake[s]["reached"] and 1 not in real[s]["reached"]
        assert abs(fake[s]["reached"][2] - real[s]["reached"][2]) <= TAKEOFF_TOL_S, (name, s)


def test_staging_arrival_exit_and_join_times_match(flown):
    name, _plan, real, fake = flown
    for s in real:
        r, f = real[s]["reached"], fake[s]["reached"]
        assert abs(f[3] - r[3]) <= STAGING_ARRIVE_TOL_S, (name, s, "arrive", r[3], f[3])
        assert abs(f[4] - r[4]) <= STAGING_EXIT_TOL_S, (name, s, "exit", r[4], f[4])
        assert abs(f[5] - r[5]) <= JOIN_TOL_S, (name, s, "join", r[5], f[5])


def test_protection_loiter_radius_and_direction_match(flown):
    name, plan, real, fake = flown
    for ac in plan["aircraft"]:
        s = int(ac["sysid"])
        assert real[s]["direction"] == fake[s]["direction"] == ac["direction"]
        assert abs(fake[s]["radius_m"] - real[s]["radius_m"]) <= RADIUS_TOL_M[name], \
            (name, s, real[s]["radius_m"], fake[s]["radius_m"])
        # and both fly wider than commanded: ArduPlane's altitude scaling plus its L1 offset
        assert real[s]["radius_m"] > ac["commanded_radius_m"] + 3.0


def test_first_entry_into_the_convoy_disk_matches(flown):
    name, _plan, real, fake = flown
    for s in real:
        assert abs(fake[s]["first_entry_s"] - real[s]["first_entry_s"]) <= FIRST_ENTRY_TOL_S, \
            (name, s, real[s]["first_entry_s"], fake[s]["first_entry_s"])


def _airspeed_steps(times_s, speeds_mps, commands):
    """Per DO_CHANGE_SPEED: (seconds to come within 0.5 m/s of it, airspeed 3 s and 6 s after)."""
    out = []
    for t_cmd, target in commands:
        k = times_s >= t_cmd
        tt, vv = times_s[k] - t_cmd, speeds_mps[k]
        near = np.nonzero(np.abs(vv - target) <= 0.5)[0]
        out.append((float(tt[near[0]]) if len(near) else math.inf,
                    float(np.interp(3.0, tt, vv)), float(np.interp(6.0, tt, vv))))
    return out


def test_do_change_speed_response_matches():
    """Airspeed steps 22 -> 18 -> 26 -> 22 m/s on the circle (speed-steps/), real vs the fake
    aircraft flying the same steps at the same height and field."""
    from convoy_mav.sim.aircraft import Aircraft

    src = DATA / "speed-steps"
    cmds = json.loads((src / "commands.json").read_text())
    ev = read_events(src / "telemetry.tlog")[cmds["sysid"]]
    t = np.array([a for a, _ in ev.airspeed]) - ev.boot_offset_s        # vehicle boot time
    v = np.array([b for _, b in ev.airspeed])
    steps = [(c["t_boot_s"], c["airspeed_mps"]) for c in cmds["do_change_speed"]]
    real = _airspeed_steps(t, v, steps)

    ac = Aircraft(personality="ardupilot", home_lat_deg=-35.363262, home_lon_deg=149.165237, home_alt_amsl_m=0.0,
                  airspeed_mps=22.0, start_airborne=True, start_alt_m=100.0,
                  params={k: v for k, v in SITL_LIKE_PARAMS.items()})
    ac.step(30.0)                           # settled in its loiter at the cruise airspeed
    ft, fv, t_now = [], [], 0.0
    fake_steps = []
    for i, (_t, target) in enumerate(steps):
        fake_steps.append((t_now, target))
        ac.change_speed(0, target)
        for _ in range(600):                # 60 s at 10 Hz, as the SITL had between commands
            ac.step(0.1)
            t_now += 0.1
            ft.append(t_now)
            fv.append(ac.airspeed_mps)
    fake = _airspeed_steps(np.array(ft), np.array(fv), fake_steps)
    for (rt, r3, r6), (ft_, f3, f6), (_t, target) in zip(real, fake, steps):
        assert rt < 15.0                    # the real aircraft gets there, in 8-11 s
        assert abs(ft_ - rt) <= 3.0, (target, rt, ft_)
        assert abs(f3 - r3) <= 1.2 and abs(f6 - r6) <= 1.2, (target, (r3, r6), (f3, f6))
