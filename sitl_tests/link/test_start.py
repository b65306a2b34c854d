"""`convoy-mav start`: schedule and phase keeping in vehicle time, against sped-up fake vehicles."""

from __future__ import annotations

import io
import signal
import statistics
import threading

import numpy as np
import pytest

from convoy_mav.cli import main
from convoy_mav.link.errors import PrecheckError
from convoy_mav.control.fleet import start_fleet
from convoy_mav.control.phase import FleetReference
from convoy_mav.link.upload import upload_fleet
from convoy_mav.sim.fleet import Fleet
from link_peers import make_start_plan_dir

SPEEDUP = 20.0


@pytest.mark.timeout(240)
@pytest.mark.parametrize("autopilot,n", [("ardupilot", 5), ("px4", 3)])
def test_start_schedule_reproduces_planned_entry_spacing(tmp_path, autopilot, n):
    plan = make_start_plan_dir(tmp_path / "plan", n=n, autopilot=autopilot)
    # 2x, not 20x: the fake fleet steps its flight in wall-clock ticks, so at 20x an arming
    # lands on a 0.4 s grid of vehicle time, and a host busy with three other test processes
    # wakes the start loop 0.1 s late now and then: 1 s of vehicle time at 10x (CI 2026-12-20:
    # uav1 -> uav2 1.02-1.07 s off under the full suite, 0.1 s alone; at 5x too, 1.07 s, on a host
    # also flying a second suite); 2x keeps a 0.2 s late wake-up at 0.4 s of vehicle time
    with Fleet(count=n, autopilot=autopilot, speedup=SPEEDUP / 10) as fleet:
        assert upload_fleet(plan, fleet.endpoints, progress=False).ok
        out = io.StringIO()
        rep = start_fleet(plan, fleet.endpoints, duration_s=100 + 45 * (n - 1) / n, out=out)
        assert all(not s.error for s in rep.statuses), [s.error for s in rep.statuses]
        for v in fleet.vehicles:
            assert v.call(lambda x: (x.aircraft.mode, x.aircraft.armed)) == ("AUTO", True)
    spacing = rep.entry_spacing()
    assert len(spacing) == n - 1, [s.entries_s for s in rep.statuses]
    for a, b, planned, measured in spacing:
        assert abs(measured - planned) < 1.0, (a, b, planned, measured)
    # plain status lines when the output is not a terminal
    lines = out.getvalue().splitlines()
    assert lines and all("\r" not in ln for ln in lines) and "uav1" in lines[-1]


@pytest.mark.timeout(120)
def test_keep_phase_pulls_back_an_aircraft_started_15s_late(tmp_path):
    # 200 m circles, entries about 19 s apart: uav2 started 15 s late still flies ahead of uav3,
    # so catching up passes nobody. (The 150 m circles' 14.3 s put it 0.7 s behind uav3, whose
    # slot it then takes -- control.phase.reslot steers no aircraft through its neighbour: that
    # is test_separation's late aircraft.)
    plan = make_start_plan_dir(tmp_path / "plan", n=3, autopilot="ardupilot", radius_m=200.0)
    with Fleet(count=3, autopilot="ardupilot", speedup=SPEEDUP) as fleet:
        assert upload_fleet(plan, fleet.endpoints, progress=False).ok
        # circle correction off: the loiters are flown wider than commanded, and each
        # aircraft's rewrite (at its own time) would move the phases this test reads. The
        # spacing is re-timed for that wider circle's lap, which takes a little off uav2's lag:
        # started 15 s late, it still needs its top airspeed
        rep = start_fleet(plan, fleet.endpoints, duration_s=300, keep_phase=True, delays_s={"uav2": 15.0},
                          out=io.StringIO(), correct_circle=False)
        speeds = [v.call(lambda x: x.aircraft._eas_target) for v in fleet.vehicles]
    assert all(not s.error for s in rep.statuses)

    def relative_late(t_lo, t_hi):
        """uav2's timing error relative to the others, averaged over [t_lo, t_hi] s after T0."""
        rows = {}
        for t, name, ahead in rep.samples:
            if t_lo <= t <= t_hi:
                rows.setdefault(round(t), {})[name] = ahead
        rel = [r["uav2"] - statistics.mean([r["uav1"], r["uav3"]]) for r in rows.values() if len(r) == 3]
        assert rel, "no samples with all three aircraft on the circle"
        return statistics.mean(rel)

    # on its circle is recognised from the flown track (control.circle), so the approach to the
    # circle no longer counts: uav2 (started at 34 s) is on its circle from about 100 s
    assert relative_late(100, 120) < -7.0        # it did start late ...
    assert abs(relative_late(260, 300)) < 2.0    # ... and was pulled back within a few laps
    late = [v for t, name, v in rep.speed_commands if name == "uav2"]
    assert late and 25.0 <= max(late) <= 26.0        # it sped up, near its limit and never beyond
    assert all(18.0 <= v <= 26.0 for t, name, v in rep.speed_commands)
    # after monitoring, every aircraft is back at its planned airspeed
    assert speeds == [22.0, 22.0, 22.0]


@pytest.mark.timeout(60)
def test_ctrl_c_stops_monitoring_and_leaves_aircraft_loitering(tmp_path):
    plan = make_start_plan_dir(tmp_path / "plan", n=2, autopilot="px4")
    with Fleet(count=2, autopilot="px4", speedup=SPEEDUP) as fleet:
        assert upload_fleet(plan, fleet.endpoints, progress=False).ok
        out = io.StringIO()
        done = threading.Event()

        def ctrl_c():
            # as a terminal's Ctrl-C: SIGINT to the main thread, once monitoring is under way
            # (three status lines after T0). Raised from this thread with raise_signal, CPython
            # may not notice it for a long time on a loaded machine (the eval breaker is
            # recomputed in the receiving thread), which is not what a user's Ctrl-C does.
            while not done.wait(0.05):
                if out.getvalue().count("T0+") >= 3:
                    signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)
                    return
        th = threading.Thread(target=ctrl_c, daemon=True)
        th.start()
        try:
            rep = start_fleet(plan, fleet.endpoints, out=out)     # no duration: until Ctrl-C
        finally:
            done.set()
            th.join()
        assert rep.interrupted
        assert "monitoring stopped" in out.getvalue()
        for v in fleet.vehicles:
            assert v.call(lambda x: (x.aircraft.mode, x.aircraft.armed, x.aircraft.airborne)) == ("AUTO", True, True)


@pytest.mark.timeout(30)
def test_start_cli_refuses_dialect_mismatch_and_bad_args(tmp_path, capsys):
    plan = make_start_plan_dir(tmp_path / "plan", n=2, autopilot="ardupilot")
    with Fleet(count=2, autopilot="px4") as fleet:
        with pytest.raises(PrecheckError, match="nothing was sent"):
            start_fleet(plan, fleet.endpoints, duration_s=1)
        assert all(v.call(lambda x: x.aircraft.armed) is False for v in fleet.vehicles)
        assert main(["start", str(plan), "--connect", fleet.endpoints[0], "--delay", "uav9=3"]) == 2
        assert "--delay uav9: not an aircraft of the plan" in capsys.readouterr().err
        assert main(["start", str(plan), "--connect", fleet.endpoints[0], "--battery-reserve", "120"]) == 2
        assert capsys.readouterr().err.strip() == "convoy-mav start: error: --battery-reserve 120: expected 0-100 (percent)"
        assert main(["start", str(plan), "--connect", fleet.endpoints[0], "--lost-after", "0"]) == 2
        assert capsys.readouterr().err.strip() == "convoy-mav start: error: --lost-after 0: expected > 0 s"


@pytest.mark.timeout(60)
def test_start_cli_end_to_end(tmp_path, capsys):
    plan = make_start_plan_dir(tmp_path / "plan", n=2, autopilot="px4")
    with Fleet(count=2, autopilot="px4", speedup=SPEEDUP) as fleet:
        args = sum((["--connect", e] for e in fleet.endpoints), [])
        assert main(["upload", str(plan), *args]) == 0
        assert main(["start", str(plan), *args, "--duration", "130", "--keep-phase"]) == 0
    out = capsys.readouterr().out
    assert "entry spacing uav1 -> uav2: planned 21.4 s, measured 2" in out


@pytest.mark.timeout(60)
def test_release_from_staging_hold_keeps_planned_spacing(tmp_path):
    """Release timing (form b): all take off together and hold; the ground releases each to its
    circle (MISSION_SET_CURRENT release_seq) on schedule."""
    plan = make_start_plan_dir(tmp_path / "plan", n=2, autopilot="px4", staging_north_m=400.0)
    # the ground times each release on its own loop: at 20x a 50 ms stall of this process under
    # CI load is a 1 s release error, so this one runs at 10x
    with Fleet(count=2, autopilot="px4", speedup=SPEEDUP / 2) as fleet:
        assert upload_fleet(plan, fleet.endpoints, progress=False).ok
        rep = start_fleet(plan, fleet.endpoints, duration_s=200, out=io.StringIO())
    assert all(s.released and not s.error for s in rep.statuses)
    (a, b, planned, measured), = rep.entry_spacing()
    # measured 0.65-0.9 s wider than planned at 5x and 10x alike (and 1.01-1.03 s twice on the
    # loaded CI machine): a systematic error of this synthetic PX4 release plan, not load; the
    # bound catches a release off by a second or more, not that
    assert abs(measured - planned) < 1.5, (planned, measured)


@pytest.mark.timeout(150)
def test_keep_phase_on_a_lossy_link_holds_spacing_without_driving_the_first_joiner(tmp_path):
    """20 % loss, duplicates and reordering: lost position samples, MISSION_CURRENTs, stream-rate
    requests, armings and speed commands. The first aircraft on the circle has no "other UAVs" to
    keep spacing against, so it must not be steered (let alone to a limit) by the plan's clock or
    by a median of whoever happened to get through; the spacing still converges."""
    plan = make_start_plan_dir(tmp_path / "plan", n=3, autopilot="ardupilot")
    duration_s = 300.0
    # 12.5x: the speed commands are timed on this process's loop, and on a loaded CI machine a
    # 60 ms stall at 25x was 1.5 s of vehicle time (worst error 1.61 s once)
    with Fleet(count=3, autopilot="ardupilot", speedup=12.5, loss=0.2, duplicate=0.05, reorder=0.05,
               seed=3) as fleet:
        assert upload_fleet(plan, fleet.endpoints, progress=False).ok
        rep = start_fleet(plan, fleet.endpoints, duration_s=duration_s, keep_phase=True, out=io.StringIO())
        speeds = [v.call(lambda x: x.aircraft._eas_target) for v in fleet.vehicles]
    assert all(not s.error for s in rep.statuses), [s.error for s in rep.statuses]
    first = min(rep.samples)[1]          # the first aircraft with a sample on the circle
    first_cmds = [v for t, name, v in rep.speed_commands if name == first]
    assert all(18.0 < v < 26.0 for v in first_cmds), (first, first_cmds)
    assert all(18.0 <= v <= 26.0 for t, name, v in rep.speed_commands)
    # over the last lap every aircraft's error relative to the other two is within 1 s (the
    # default scenario's handoff slack is 3.15 s)
    # (samples of the three rarely share a time on a lossy sped-up link, so each aircraft's
    # error is interpolated onto one grid over the last lap and compared at every instant)
    t_from = duration_s - rep.lap_s
    per = {}
    for t, name, ahead in sorted(rep.samples):
        if t >= t_from:
            per.setdefault(name, ([], []))
            per[name][0].append(t)
            per[name][1].append(ahead)
    assert len(per) == 3 and all(len(ts) > rep.lap_s / 4 for ts, _ in per.values()), \
        {n: len(ts) for n, (ts, _) in per.items()}
    lo = max(ts[0] for ts, _ in per.values())
    hi = min(ts[-1] for ts, _ in per.values())
    grid = np.arange(lo, hi, 0.5)
    assert grid.size > rep.lap_s, (lo, hi)
    err = {n: np.interp(grid, ts, a) for n, (ts, a) in per.items()}
    worst = max(float(np.max(np.abs(err[n] - np.mean([err[m] for m in err if m != n], axis=0))))
                for n in err)
    assert worst < 1.0, worst
    assert speeds == [22.0, 22.0, 22.0]      # planned airspeed restored, even over the lossy link


def test_fleet_reference_counts_only_settled_aircraft_with_fresh_samples():
    ref = FleetReference(settle_s=8.0, stale_s=4.0)
    for t in range(0, 20):                       # uav1 on its circle from t=0, ahead by 3 s
        ref.update("uav1", float(t), 3.0)
    assert ref.reference_s({"uav1": 19.0}) is None          # alone: no "other UAVs"
    for t in range(12, 20):                      # uav2 joined at t=12: 7 s on the circle, joining
        ref.update("uav2", float(t), -9.0)
    assert ref.reference_s({"uav1": 19.0, "uav2": 19.0}) is None
    ref.update("uav2", 20.0, -1.0)               # 8 s on the circle: settled
    ref.update("uav1", 20.0, 3.0)
    assert ref.reference_s({"uav1": 20.0, "uav2": 20.0}) == 1.0
    for t in range(0, 21):
        ref.update("uav3", float(t), 2.0)
    assert ref.reference_s({"uav1": 20.0, "uav2": 20.0, "uav3": 20.0}) == 2.0
    # uav2's samples stop coming through: after stale_s it no longer pulls the median
    for t in range(21, 26):
        ref.update("uav1", float(t), 3.0)
        ref.update("uav3", float(t), 2.0)
    assert ref.reference_s({"uav1": 25.0, "uav2": 25.0, "uav3": 25.0}) == 2.5
    # ... and when they resume, it must settle again (a gap longer than stale_s restarts the stretch)
    ref.update("uav2", 26.0, -1.0)
    assert not ref.settled("uav2", 26.0)
    ref.update("uav2", 30.0, -1.0)
    ref.update("uav2", 34.0, -1.0)
    assert ref.settled("uav2", 34.0)
    # leaving the circle (not on the loiter item, or far from it) ends the stretch at once
    ref.update("uav3", 26.0, None)
    assert not ref.settled("uav3", 26.0)
