"""`start --crew`: the crew arms and launches each aircraft when it can (here the second 35 s
later than the plan's interval); start arms nothing, takes T0 from the first take-off and
releases each hold by position, so both still fly their slots."""

from __future__ import annotations

import io
import json
import threading
import time

import pytest

from convoy_mav.cli import main
from convoy_mav.control.fleet import start_fleet
from convoy_mav.link.upload import upload_fleet
from convoy_mav.sim.fleet import Fleet

SPEEDUP = 10.0
SCENARIO = """
name = "crew"
[convoy]
lat_deg = -35.3524466
lon_deg = 149.1751376
ground_alt_m = 584.0
[launch]
lat_deg = -35.363262
lon_deg = 149.165237
alt_amsl_m = 584.0
heading_deg = 30.0
interval_s = 40.0
[sensor]
radius_m = 70.0
[aircraft]
count = 2
autopilot = "ardupilot"
airspeed_mps = 22.0
max_bank_deg = 35.0
altitude_m = 100.0
min_airspeed_mps = 18.0
max_airspeed_mps = 24.0
"""


def _crew(fleet, launches_s: dict[int, float], stop: threading.Event) -> None:
    """The crew: AUTO, then arm, each aircraft at its moment (vehicle seconds from now)."""
    t0 = time.monotonic()
    for i, at in sorted(launches_s.items(), key=lambda kv: kv[1]):
        while time.monotonic() - t0 < at / SPEEDUP:
            if stop.wait(0.01):
                return
        fleet.vehicles[i].call(lambda v: (v.aircraft.set_mode("AUTO"), v.aircraft.arm(True)))


def _planned(tmp_path):
    """The crew scenario planned: (plan directory, plan.json)."""
    (tmp_path / "crew.toml").write_text(SCENARIO)
    assert main(["plan", str(tmp_path / "crew.toml"), "--out", str(tmp_path / "p")]) == 0
    plan = tmp_path / "p"
    return plan, json.loads((plan / "plan.json").read_text())


def _fleet():
    return Fleet(count=2, autopilot="ardupilot", speedup=SPEEDUP, home=(-35.363262, 149.165237, 584.0),
                 headings_deg=[30.0, 30.0])


@pytest.mark.timeout(240)
def test_crew_launch_late_and_released_by_position(tmp_path):
    plan, doc = _planned(tmp_path)
    assert doc["missions"]["timing"] == "release"
    last_join = max(r["join_s"] for r in doc["schedule"])
    with _fleet() as fleet:
        assert upload_fleet(plan, fleet.endpoints, progress=False, out=io.StringIO()).ok
        stop = threading.Event()
        # uav1 when start has begun watching, uav2 75 s after it: 35 s later than the plan's 40 s
        crew = threading.Thread(target=_crew, args=(fleet, {0: 20.0, 1: 95.0}, stop), daemon=True)
        crew.start()
        try:
            rep = start_fleet(plan, fleet.endpoints, duration_s=last_join + 120.0, start_mode="crew",
                              out=io.StringIO(), position_rate_hz=5 * SPEEDUP, correct_circle=False)
        finally:
            stop.set()
            crew.join(5)
    st = {s.name: s for s in rep.statuses}
    assert all(not s.error for s in st.values()), [s.error for s in st.values()]
    spacing = doc["missions"]["entry_spacing_s"]
    for s in st.values():
        assert s.release_t_s is not None, s.name
        # released within the tolerance start keeps (a quarter of the entry spacing, 0.5-2 s)
        assert abs(s.release_phase_s) <= max(0.5, min(2.0, 0.25 * spacing)), (s.name, s.release_phase_s)
    # launched 35 s late, uav2 still holds its slot: the spacing of first entries is the plan's
    # (both re-timed to the lap the fleet flies: the fake flies this plan's circle 3 % short)
    (a, b, planned, measured), = rep.entry_spacing()
    assert abs(measured - planned) <= 1.0, (planned, measured, st["uav2"].release_laps_late, rep.retimed_lap_s)
    assert st["uav2"].release_laps_late >= 1          # its late launch made it wait whole laps


@pytest.mark.timeout(180)
def test_an_aircraft_the_crew_never_launches_is_reported_with_the_coverage_left(tmp_path):
    plan, doc = _planned(tmp_path)
    uav2_launch = next(r["start_s"] for r in doc["schedule"] if r["name"] == "uav2")
    with _fleet() as fleet:
        assert upload_fleet(plan, fleet.endpoints, progress=False, out=io.StringIO()).ok
        stop = threading.Event()
        crew = threading.Thread(target=_crew, args=(fleet, {0: 10.0}, stop), daemon=True)   # uav2 stays
        crew.start()
        out = io.StringIO()
        try:
            # the grace is one launch interval (40 s) after uav2's launch
            rep = start_fleet(plan, fleet.endpoints, duration_s=uav2_launch + 40.0 + 20.0, start_mode="crew",
                              out=out, position_rate_hz=5 * SPEEDUP, correct_circle=False)
        finally:
            stop.set()
            crew.join(5)
    text = out.getvalue()
    (t, names), = rep.missing
    assert names == ["uav2"] and uav2_launch + 40.0 <= t <= uav2_launch + 40.0 + 5.0, (t, uav2_launch)
    line = next(x for x in text.splitlines() if "has not taken off" in x)
    assert line.startswith("uav2 has not taken off") and "its slot stays empty" in line
    n = doc["n_required"]
    assert f"flying 1 of 2 ({n} needed)" in line
    # one aircraft of a fleet that needs 2 sees the convoy for one dwell per lap: the paper's bound
    bound = 100 * doc["dwell_s"] / doc["lap_s"]
    assert f"at best {bound:.1f} %" in line, line
