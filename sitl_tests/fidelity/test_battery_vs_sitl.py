"""The fake ArduPlane's battery and low-battery failsafe against ArduPlane SITL's
(sitl_tests/data/arduplane/battery-rtl: ArduPilot 90700977, plane.parm, BATT_CAPACITY 600 mAh,
BATT_LOW_MAH 150, BATT_FS_LOW_ACT 1 (RTL), RTL_AUTOLAND 2 as the lab sets it, missions/wide_sensor
flown by `lab.sitl_dryrun`). SITL: "Battery 1 is low ... used 450 mAh" 103.6 s after arming, RTL,
and at once AUTO at the mission's landing sequence; 11.3 A at its 48 % cruise throttle."""

from __future__ import annotations

from pathlib import Path

import pytest
from pymavlink import mavutil

from convoy_mav.cli import main

DATA = Path(__file__).resolve().parents[1] / "data" / "arduplane" / "battery-rtl"
ARDUPLANE_RTL, ARDUPLANE_AUTO = 11, 10


def _events(tlog: Path) -> dict:
    """Seconds after arming of the low-battery text and of each mode, and the cruise current."""
    log = mavutil.mavlink_connection(str(tlog))
    t_arm, modes, low, cruise = None, [], None, []
    while (m := log.recv_match(type=["HEARTBEAT", "SYS_STATUS", "STATUSTEXT", "VFR_HUD"])) is not None:
        if m.get_srcSystem() != 1:
            continue
        t = m._timestamp
        if m.get_type() == "HEARTBEAT" and m.type != 6:
            if t_arm is None and m.base_mode & 128:
                t_arm = t
            if t_arm is not None and (not modes or modes[-1][1] != m.custom_mode):
                modes.append((t - t_arm, m.custom_mode))
        elif t_arm is None:
            continue
        elif m.get_type() == "STATUSTEXT" and "Battery 1 is low" in m.text and low is None:
            low = (t - t_arm, m.text)
        elif m.get_type() == "SYS_STATUS" and 50.0 <= t - t_arm <= 100.0:
            cruise.append(m.current_battery / 100.0)
    log.close()
    return {"low": low, "modes": modes, "cruise_a": sum(cruise) / len(cruise) if cruise else None}


@pytest.mark.timeout(240)
def test_fake_battery_runs_out_and_fails_safe_as_arduplane_sitl(tmp_path):
    sitl = _events(DATA / "telemetry.tlog")
    assert sitl["low"] is not None and "used 450 mAh" in sitl["low"][1]
    out = tmp_path / "dry"
    params = ["BATT_CAPACITY=600", "BATT_LOW_MAH=150", "BATT_FS_LOW_ACT=1", "RTL_AUTOLAND=2"]
    main(["dryrun", str(DATA / "plan"), "--out", str(out), "--speedup", "10", "--laps", "6", "--no-land",
          *[x for p in params for x in ("--sim-param", p)]])
    fake = _events(out / "telemetry.tlog")
    assert fake["low"] is not None and "used 450 mAh" in fake["low"][1]
    # the same draw at cruise (SITL's 50 A x throttle^2), the failsafe within 20 % of SITL's moment
    # (the fake draws less than SITL in the climb to 150 m: 121 s beside 103.6 s)
    assert fake["cruise_a"] == pytest.approx(sitl["cruise_a"], abs=0.6)
    assert abs(fake["low"][0] - sitl["low"][0]) <= 0.2 * sitl["low"][0], (fake["low"], sitl["low"])
    # what it does then: ArduPlane's RTL with RTL_AUTOLAND 2 is AUTO at the landing sequence
    assert sitl["modes"][-1][1] == ARDUPLANE_AUTO and any(m == ARDUPLANE_RTL for _t, m in sitl["modes"])
    assert fake["modes"][-1][1] == ARDUPLANE_AUTO
