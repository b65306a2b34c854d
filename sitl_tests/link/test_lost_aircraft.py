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
