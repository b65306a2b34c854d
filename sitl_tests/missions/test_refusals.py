"""Every refusal names the aircraft and the item, as a one-line MissionError."""

from __future__ import annotations

from dataclasses import replace

import pytest

from convoy_mav.errors import MissionError
from convoy_mav.missions import ardupilot, px4
from convoy_mav.missions.build import build_fleet, build_missions, validate
from convoy_mav.missions.items import MissionItem

from mission_fixtures import built


def _one_line(exc: pytest.ExceptionInfo) -> str:
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def _with_aircraft(plan, i, **kw):
    acs = list(plan.aircraft)
    acs[i] = replace(acs[i], **kw)
    return replace(plan, aircraft=tuple(acs))


def test_radius_below_turn_radius():
    plan, fleet, _m, _ = built("default")
    bad = _with_aircraft(plan, 2, radius_m=fleet.options.turn_radius_m - 5.0)
    with pytest.raises(MissionError) as e:
        build_fleet(bad, fleet.options)
    assert _one_line(e).startswith("uav3 item NAV_LOITER_UNLIM: radius")
    assert "turn radius" in str(e.value)


def test_capacity():
    plan, fleet, _m, _ = built("default")
    with pytest.raises(MissionError) as e:
        build_missions(plan, fleet=replace(fleet, options=replace(fleet.options, max_items=5)))
    # home, take-off, speed, departure, staging arrival, staging, join, circle, and the way home:
    # DO_LAND_START, leave, transit, entry, final approach, NAV_LAND
    assert _one_line(e).startswith("uav1: 14 mission items exceed the capacity max_items=5")


def test_altitude_limits():
    plan, fleet, _m, _ = built("px4")
    with pytest.raises(MissionError) as e:
        build_missions(plan, fleet=replace(fleet, options=replace(fleet.options, max_alt_m=60.0)))
    msg = _one_line(e)
    assert msg.startswith("uav1 item 2 (NAV_WAYPOINT): altitude 80.0 m is outside the limits [30, 60]")


def test_airspeed_outside_scenario_range():
    plan, fleet, _m, _ = built("default")
    bad = _with_aircraft(plan, 0, airspeed_mps=30.0)
    with pytest.raises(MissionError) as e:
        build_missions(bad, fleet=fleet)
    assert _one_line(e).startswith("uav1 item 2 (DO_CHANGE_SPEED): airspeed 30 m/s outside [18.0, 24.0]")


def test_unknown_autopilot_and_timing():
    plan, fleet, _m, _ = built("default")
    with pytest.raises(MissionError, match="uav1: autopilot 'inav'"):
        build_missions(_with_aircraft(plan, 0, autopilot="inav"), fleet=fleet)
    with pytest.raises(MissionError, match="timing 'later'"):
        build_missions(plan, timing="later", fleet=fleet)


def _items(*rows):
    return [MissionItem(seq=k, **kw) for k, kw in enumerate(rows)]


HOME = dict(command=16, frame=0, current=1, x=-353632620, y=1491652370, z=584.0)
WP = dict(command=16, frame=6, x=-353632620, y=1491652370, z=100.0)


@pytest.mark.parametrize("dialect, rows, expect", [
    (px4, [dict(command=18, frame=6, param1=2, param3=100, x=1, y=1, z=100)],
     "uav9 item 0 (NAV_LOITER_TURNS): PX4 does not support NAV_LOITER_TURNS"),
    (px4, [dict(command=16, frame=11, x=1, y=1, z=100)],
     "uav9 item 0 (NAV_WAYPOINT): frame 11 not accepted by PX4"),
    (px4, [WP, dict(command=178, frame=6, param2=20)],
     "uav9 item 1 (DO_CHANGE_SPEED): frame 6 not accepted by PX4"),
    (px4, [dict(command=93, frame=2, param1=-1, param2=12)],
     "uav9 item 0 (NAV_DELAY): NAV_DELAY time-of-day form waits a day"),
    (ardupilot, [HOME, dict(command=93, frame=2, param1=30)],
     "uav9 item 1 (NAV_DELAY): NAV_DELAY is skipped by ArduPlane while armed"),
    (ardupilot, [HOME, dict(command=16, frame=1, x=1, y=1, z=100)],
     "uav9 item 1 (NAV_WAYPOINT): frame 1 not accepted by ArduPilot"),
    (ardupilot, [HOME, dict(command=18, frame=6, param1=1, param3=300.5, x=1, y=1, z=100)],
     "uav9 item 1 (NAV_LOITER_TURNS): radius 300.5 m is not stored exactly"),
    (ardupilot, [HOME, dict(command=18, frame=6, param1=300, param3=100, x=1, y=1, z=100)],
     "uav9 item 1 (NAV_LOITER_TURNS): turns 300"),
    (ardupilot, [HOME, dict(command=17, frame=6, param3=0.5, x=1, y=1, z=100)],
     "uav9 item 1 (NAV_LOITER_UNLIM): radius 0.5 m would fall back to WP_LOITER_RAD"),
    (ardupilot, [HOME, dict(command=178, frame=2, param1=1, param2=15)],
     "uav9 item 1 (DO_CHANGE_SPEED): speed type 1"),
    (ardupilot, [HOME, dict(command=16, frame=6, x=1, y=1, z=10.0)],
     "uav9 item 1 (NAV_WAYPOINT): altitude 10.0 m is outside the limits"),
])
def test_dialect_refusals(dialect, rows, expect):
    _p, fleet, _m, _ = built("default")
    with pytest.raises(MissionError) as e:
        validate(_items(*rows), dialect=dialect, name="uav9", opts=fleet.options)
    assert _one_line(e).startswith(expect), str(e.value)


def test_built_missions_pass_their_own_checks():
    for name in ("default", "px4", "windy"):
        plan, fleet, missions, _ = built(name)
        for ap in plan.aircraft:
            validate(missions[ap.name], dialect={"ardupilot": ardupilot, "px4": px4}[ap.autopilot],
                     name=ap.name, opts=fleet.options)
