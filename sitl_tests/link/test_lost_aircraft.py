"""start notices an aircraft lost from its slot within a lap -- its link silent, out of its mission
(RTL), or its battery below the reserve -- says so with the coverage left, and sends it nothing."""

from __future__ import annotations

import io
import threading
import time

import pytest

from convoy_mav.control.fleet import start_fleet
from convoy_mav.link.upload import upload_fleet
from convoy_mav.sim.fleet import Fleet
from link_peers import make_start_plan_dir

SPEEDUP = 20.0


def _after(fleet, t_wall_s: float, stop: threading.Event, what) -> threading.Thread:
    def go():
        if not stop.wait(t_wall_s):
            what(fleet)
    th = threading.Thread(target=go, daemon=True)
    th.start()
    return th


@pytest.mark.timeout(150)
def test_silent_link_and_rtl_are_found_within_a_lap(tmp_path):
    plan = make_start_plan_dir(tmp_path / "plan", n=3, autopilot="ardupilot")
    with Fleet(count=3, autopilot="ardupilot", speedup=SPEEDUP) as fleet:
        assert upload_fleet(plan, fleet.endpoints, progress=False).ok
        stop = threading.Event()
        t_cut = 150.0 / SPEEDUP           # 150 vehicle s: every aircraft is on its circle by then
        marks: dict[str, float] = {}

        def cut(f):
            marks["uav2"] = time.monotonic()
            f.vehicles[1].drop_link(60.0)

        def rtl(f):
            marks["uav3"] = time.monotonic()
            f.vehicles[2].call(lambda v: v.aircraft.set_mode("RTL"))
        threads = [_after(fleet, t_cut, stop, cut), _after(fleet, t_cut + 1.0, stop, rtl)]
        out = io.StringIO()
        t0 = time.monotonic()
        try:
            rep = start_fleet(plan, fleet.endpoints, duration_s=240.0, out=out, correct_circle=False)
        finally:
            stop.set()
            for th in threads:
                th.join(2)
        mode_after = fleet.vehicles[2].call(lambda v: v.aircraft.mode)
    lap = rep.lap_s
    lost = {name: (t, why) for t, name, why in rep.lost}
    assert set(lost) == {"uav2", "uav3"}, rep.lost
    assert lost["uav2"][1].startswith("no position for"), lost
    assert lost["uav3"][1] == "left its mission: mode RTL", lost
    for name in ("uav2", "uav3"):
        # found within a lap of the event (vehicle seconds since T0 against when it was done)
        t_event = (marks[name] - t0) * SPEEDUP
        assert lost[name][0] - t_event <= lap, (name, lost[name][0], t_event, lap)
    assert mode_after == "RTL"                 # nothing was sent to it: it flies home as it chose
    text = out.getvalue()
    line = next(x for x in text.splitlines() if "lost at" in x)
    assert "its slot stays empty" in line and "of 3" in line, line
    assert rep.status("uav1").error == ""      # the one still on its slot is left alone


@pytest.mark.timeout(150)
@pytest.mark.parametrize("action", [1, 0])
def test_a_low_battery_rtl_is_found_and_the_battery_reported(tmp_path, action):
    # ArduPlane's low failsafe as the fake acts it: BATT_LOW_MAH left of BATT_CAPACITY, action 1
    # (RTL). SITL's draw at cruise (~48 % throttle) is ~11 A, 3 mAh a vehicle second; the take-off
    # at full throttle ~50 A: 600 mAh leave ~130-170 s of flight before 150 mAh are left
    plan = make_start_plan_dir(tmp_path / "plan", n=2, autopilot="ardupilot")
    params = {"BATT_CAPACITY": 600.0, "BATT_LOW_MAH": 150.0, "BATT_FS_LOW_ACT": float(action)}
    with Fleet(count=2, autopilot="ardupilot", speedup=SPEEDUP, params=params) as fleet:
        assert upload_fleet(plan, fleet.endpoints, progress=False).ok
        out = io.StringIO()
        rep = start_fleet(plan, fleet.endpoints, duration_s=260.0, out=out, correct_circle=False,
                          battery_reserve_pct=10.0 if action else 30.0)
        modes = [v.call(lambda x: (x.aircraft.mode, x.aircraft.battery_remaining_pct)) for v in fleet.vehicles]
    lost = {name: (t, why) for t, name, why in rep.lost}
    assert set(lost) == {"uav1", "uav2"}, (rep.lost, modes)
    for name, (t, why) in lost.items():
        if action:       # the failsafe (an RTL) is what start sees first: 25 % left, over a 10 % reserve
            assert why == "left its mission: mode RTL", (name, why)
        else:            # no failsafe action: the aircraft flies on, and the reserve says it
            assert why.startswith("battery ") and why.endswith("below the 30 % reserve"), (name, why)
            assert 15 <= int(why.split()[1]) < 30, why
    assert all(m == ("RTL" if action else "AUTO") and 0 <= pct <= 30 for m, pct in modes), modes
