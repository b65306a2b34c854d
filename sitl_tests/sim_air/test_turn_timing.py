"""The time a turn at a waypoint costs on the fake ArduPlane, against the timeline's line capture.

ArduPlane navigates at 10 Hz: it finds a leg complete on a tick once past the finish line and
steers for the next one a tick later (ModeAuto::navigate -> mission.update -> verify_nav_wp). The
fake navigates the same way; timeline.line_capture models it with nav_dt_s. On the lab's SITL
runs the aircraft turning 65 deg at the departure waypoint came 0.09-0.14 s late against the fleet
while the timeline integrated a continuous law."""

from __future__ import annotations

import math

import numpy as np
import pytest
from air_helpers import Mission, make

from convoy_mav.missions import timeline as tl
from convoy_mav.sim.aircraft import CMD_NAV_WAYPOINT

LEG1_M, ALONG_M = 600.0, 800.0


def _time_along_second_leg(turn_deg: float) -> tuple[float, float, float, float]:
    """(seconds from crossing W's finish line to ALONG_M along the next leg, TAS m/s, turn
    efficiency, roll limit deg) for an airborne fake ArduPlane flying north to W, then turning."""
    a = make("ardupilot", start_airborne=True, start_alt_m=100.0, start_heading_deg=0.0)
    m = Mission("ardupilot")
    m.add(CMD_NAV_WAYPOINT, p2=1.0, at=(0.0, LEG1_M), alt=100.0)          # W, 1 m acceptance
    th = math.radians(turn_deg)
    u = (math.sin(th), math.cos(th))
    m.add(CMD_NAV_WAYPOINT, p2=1.0, at=(u[0] * 3000.0, LEG1_M + u[1] * 3000.0), alt=100.0)
    a.set_mission(m.items)
    assert a.arm(True) and a.start_mission()
    rows = []
    while a.time_s < 80.0:
        a.step(0.02)
        rows.append((a.time_s, a.east_m, a.north_m - LEG1_M))
    r = np.array(rows)
    t, e, n = r[:, 0], r[:, 1], r[:, 2]
    i = np.nonzero(n >= 0.0)[0][0]                                       # W's finish line
    t_w = float(np.interp(0.0, n[i - 1:i + 1], t[i - 1:i + 1]))
    x = e * u[0] + n * u[1]
    j = np.nonzero((t > t_w) & (x >= ALONG_M))[0][0]
    t_x = float(np.interp(ALONG_M, x[j - 1:j + 1], t[j - 1:j + 1]))
    return t_x - t_w, a.true_airspeed_mps, a._limits.turn_efficiency, a.params["ROLL_LIMIT_DEG"]


def _predicted_s(turn_deg: float, v: float, k: float, roll_limit: float, roll_tau: float, nav_dt: float) -> float:
    t_cap, x_cap = tl.line_capture(int(round(turn_deg * 100)), 0, v, 0.0, 0.0, 15.0, 0.75,
                                   roll_limit, k, roll_tau, 90.0, nav_dt)
    return t_cap + (ALONG_M - x_cap) / v


@pytest.mark.parametrize("turn_deg", [30.0, 65.0])
def test_turn_at_a_waypoint_costs_what_the_ticked_line_capture_says(turn_deg):
    flown, v, k, roll_limit = _time_along_second_leg(turn_deg)
    straight, *_ = _time_along_second_leg(0.0)
    tau = 0.5                                                            # RLL2SRV_TCONST default
    ticked = _predicted_s(turn_deg, v, k, roll_limit, tau, 0.1) - _predicted_s(0.0, v, k, roll_limit, tau, 0.1)
    smooth = _predicted_s(turn_deg, v, k, roll_limit, tau, 0.0) - _predicted_s(0.0, v, k, roll_limit, tau, 0.0)
    loss = flown - straight
    assert abs(loss - ticked) < 0.03, (turn_deg, loss, ticked, smooth)
    if turn_deg >= 60.0:
        assert loss - smooth > 0.07, (loss, smooth)      # the continuous law misses it
