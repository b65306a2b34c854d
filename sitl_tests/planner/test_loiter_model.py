"""The flown-radius model (planner.loiter) against ArduPlane's source rules and real SITL flights."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from convoy_mav.dryrun.track import circle_stats
from convoy_mav.formats.tlog import read_tlog
from convoy_mav.planner.loiter import (
    LoiterModel,
    eas2tas_isa,
    loiter_model,
    store_loiter_turns_m,
    store_whole_m,
)

DATA = Path(__file__).resolve().parents[1] / "data" / "arduplane"


def test_lim_bank_zero_scales_by_eas2tas_squared():
    m = loiter_model("ardupilot", alt_amsl_m=2600.0, airspeed_eas_mps=22.0)
    k2 = eas2tas_isa(2600.0) ** 2
    assert m.aim_m(129.0) == pytest.approx(129.0 * k2)
    # L1 settles a few metres outside the aim (r = (a + sqrt(a^2 + 4c)) / 2)
    assert 2.0 < m.flown_m(129.0) - m.aim_m(129.0) < 10.0


def test_lim_bank_branches_follow_ap_l1_control():
    # Rsl = 22^2 / (g tan 30) = 85.5 m; k^2 at 2,600 m = 1.293
    m = loiter_model("ardupilot", alt_amsl_m=2600.0, airspeed_eas_mps=22.0, lim_bank_deg=30.0)
    rsl = 22.0 ** 2 / (9.80665 * math.tan(math.radians(30.0)))
    k2 = m.eas2tas ** 2
    assert m.aim_m(80.0) == pytest.approx(80.0 * k2)            # Rsl > R: straight scaling
    assert m.aim_m(100.0) == pytest.approx(rsl * k2)            # max(Rsl k^2, R): the floor
    assert m.aim_m(200.0) == pytest.approx(200.0)               # above the floor: R itself
    assert m.min_flown_m() == pytest.approx(m.settled_m(rsl * k2))


@pytest.mark.parametrize("alt", [0.0, 684.0, 1600.0, 2600.0])
@pytest.mark.parametrize("lim_bank", [0.0, 30.0])
def test_command_for_is_the_stored_radius_flying_closest_to_the_target(alt, lim_bank):
    m = loiter_model("ardupilot", alt_amsl_m=alt, airspeed_eas_mps=22.0, lim_bank_deg=lim_bank)
    for want in (120.0, 181.5, 260.0, 420.0):
        for store in (store_whole_m, store_loiter_turns_m):
            cmd = m.command_for(want, store)
            assert cmd == store(cmd)                              # as the autopilot stores it
            step = 10.0 if (store is store_loiter_turns_m and cmd > 255) else 1.0
            best = min(abs(m.flown_m(cmd + d) - want) for d in (-step, 0.0, step))
            assert abs(m.flown_m(cmd) - want) == pytest.approx(best)
            assert abs(m.flown_m(cmd) - want) <= 0.7 * step * max(1.0, m.eas2tas ** 2)


def test_loiter_turns_stores_ten_metre_steps_above_255():
    assert store_loiter_turns_m(254.6) == 255.0
    assert store_loiter_turns_m(256.0) == 260.0
    assert store_loiter_turns_m(263.0) == 260.0
    assert store_whole_m(263.4) == 263.0


def test_compensation_off_commands_the_plan_and_px4_is_the_identity():
    off = LoiterModel(compensate=False, eas2tas=1.2, tas_mps=26.0)
    assert off.command_for(150.2) == 150.0
    px4 = LoiterModel(autopilot="px4", eas2tas=1.2)
    assert px4.flown_m(150.0) == 150.0 and px4.command_for(150.0) == 150.0


@pytest.mark.parametrize("name", ["single-field0", "single-field1500", "single-field2500"])
def test_model_predicts_the_circle_arduplane_sitl_flew(name):
    """Recorded on the real SITL (NAVL1_PERIOD 15, its pitot artifact): the model's flown radius
    for the commanded one is within 0.5 m at every field (0.15 m measured: 137.7 / 157.8 / 173.5 m
    for 137.8 / 157.9 / 173.6 m). With a turn efficiency that does not fall with the airspeed it
    was 2 m wide at the 2,500 m field (28.5 m/s there)."""
    src = DATA / name
    plan = json.loads((src / "plan.json").read_text())
    ac = plan["aircraft"][0]
    items = [ln.split("\t") for ln in (src / f"{ac['name']}.waypoints").read_text().splitlines()[1:]]
    cmd = abs(float(next(f for f in reversed(items) if int(f[3]) == 17)[6]))   # NAV_LOITER_UNLIM p3
    tr = read_tlog(src / "telemetry.tlog")[int(ac["sysid"])]
    e, n = tr.enu_m(plan["convoy_lat_deg"], plan["convoy_lon_deg"])
    late = tr.time_s >= tr.time_s[-1] - 3 * float(plan["missions"]["lap_s"])
    flown = circle_stats(e[late] - ac["center_e_m"], n[late] - ac["center_n_m"]).mean_radius_m
    m = loiter_model("ardupilot", alt_amsl_m=plan["launch_alt_amsl_m"] + ac["altitude_m"],
                     airspeed_eas_mps=float(ac["airspeed_mps"]), l1_period_s=15.0, sitl_pitot=True)
    assert abs(m.flown_m(cmd) - flown) <= 0.5, (name, cmd, flown, m.flown_m(cmd))
    # and the unmodelled alternative is far off: the plain commanded radius
    assert flown - cmd > 7.0
