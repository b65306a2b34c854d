"""`upload` checks what decides an ArduPlane's flown circle (NAVL1_LIM_BANK, NAVL1_PERIOD, field
elevation, SITL's pitot and world) against what the plan assumed: a contradiction is refused before anything is
written, one line naming the parameter, both values and what to do; --no-param-check uploads."""

from __future__ import annotations

from pathlib import Path

import pytest

from convoy_mav.cli import main
from convoy_mav.export import write_plan_dir
from convoy_mav.link.vehicle_params import read_params
from convoy_mav.plan import make_plan
from convoy_mav.scenario import load_scenario
from convoy_mav.sim.fleet import Fleet
from link_peers import held


REPO = Path(__file__).resolve().parents[2]


def _plan_dir(tmp_path, count=2):
    sc = load_scenario(REPO / "missions" / "default.toml")
    import dataclasses
    sc = dataclasses.replace(sc, aircraft=dataclasses.replace(sc.aircraft, count=count, sysids=tuple(range(1, count + 1))))
    plan = make_plan(sc)
    write_plan_dir(plan, tmp_path / "plan")
    return plan, tmp_path / "plan"


@pytest.mark.timeout(90)
def test_upload_refuses_a_plan_the_vehicle_contradicts(tmp_path, capsys):
    plan, pdir = _plan_dir(tmp_path)
    assert plan.navl1_period_s == 15.0
    home = (plan.launch_lat_deg, plan.launch_lon_deg, plan.launch_alt_amsl_m)
    # and the fakes fly in ArduPilot SITL's spherical world where the plan is laid out on WGS-84
    with Fleet(count=2, home=home, params={"NAVL1_PERIOD": 17.0, "SIM_EARTH_SITL": 1.0}) as fleet:
        eps = [v for v in fleet.endpoints]
        before = [held(v) for v in fleet.vehicles]
        rc = main(["upload", str(pdir), *sum((["--connect", e] for e in eps), []), "--home-timeout", "5"])
        err = capsys.readouterr().err.strip().splitlines()
        # the headline, then one line per aircraft and reason (2 aircraft x 2 parameters)
        assert rc == 2 and len(err) == 5, err
        assert err[0] == "convoy-mav upload: error: nothing was sent (4 reasons):", err
        assert all(ln.startswith("  uav") for ln in err[1:]), err
        assert any("uav1 (sysid 1): NAVL1_PERIOD is 17 s on the vehicle, the plan assumed 15" in ln for ln in err)
        assert any("uav2 (sysid 2): NAVL1_PERIOD is 17 s" in ln for ln in err)
        assert any("the vehicle flies in ArduPilot SITL's spherical world, the plan was laid out on WGS-84" in ln
                   for ln in err)
        assert "plan again" in err[-1] and "--no-param-check" in err[-1]
        assert [held(v) for v in fleet.vehicles] == before          # nothing written
        rc = main(["upload", str(pdir), *sum((["--connect", e] for e in eps), []), "--no-param-check"])
        assert rc == 0
        assert all(len(held(v)) > 1 for v in fleet.vehicles)


@pytest.mark.timeout(60)
def test_read_params_over_mavlink_names_a_missing_one(tmp_path):
    from convoy_mav.link.connection import GroundStation
    from convoy_mav.link.errors import PrecheckError

    with Fleet(count=1, params={"NAVL1_LIM_BANK": 25.0}) as fleet, GroundStation(fleet.endpoints) as gs:
        link, info = gs.require([1], timeout_s=5.0)[1]
        got = read_params(link, 1, info.compid, ("NAVL1_LIM_BANK", "NAVL1_PERIOD"), optional=("SIM_SPEEDUP",))
        assert got == {"NAVL1_LIM_BANK": 25.0, "NAVL1_PERIOD": 15.0, "SIM_SPEEDUP": None}
        with pytest.raises(PrecheckError, match="parameter NO_SUCH_PARAM not read"):
            read_params(link, 1, info.compid, ("NO_SUCH_PARAM",), timeout_s=1.0)
