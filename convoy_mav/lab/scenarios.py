"""Scenarios of the lab: the fidelity matrix and the fixture flights, written as scenario TOML.

All launch at ArduPilot SITL's default home (CMAC, Canberra) with the convoy 1.5 km north-east,
like missions/default.toml, but at a chosen field elevation (launch point and convoy ground
alike), timing slack and wind. "Timing slack" is the fraction of a lap by which the fleet's
dwells overlap: N * dwell / lap - 1 (0.02: every handoff overlaps by 2 % of the entry spacing).
N is the paper's (eq. 24) with no handoff margin and no stated flown-radius error, so the plan has
no spare aircraft: what the matrix measures is whether the missions hold that thin a margin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

LAUNCH = (-35.363262, 149.165237)
CONVOY = (-35.3524466, 149.1751376)
N_AIRCRAFT = 5


@dataclass(frozen=True)
class Cell:
    field_m: float           # field elevation, metres AMSL (launch and convoy ground)
    slack: float             # target timing slack, fraction of a lap (N dwell / lap - 1)
    wind_mps: float          # wind speed, from the west
    wind_from_deg: float = 270.0

    @property
    def name(self) -> str:
        w = f"wind{self.wind_mps:g}" if self.wind_mps else "calm"
        return f"field{self.field_m:g}-slack{round(self.slack * 100):d}-{w}"


MATRIX = tuple(Cell(f, s, w) for f in (0.0, 1000.0, 2500.0) for s in (0.02, 0.15) for w in (0.0, 6.0))


def scenario_toml(name: str, *, field_m: float, sensor_radius_m: float, count: int = N_AIRCRAFT,
                  wind_mps: float = 0.0, wind_from_deg: float = 270.0, airspeed_mps: float = 22.0,
                  description: str = "", compensate: bool = True) -> str:
    wind = f"\n[wind]\nspeed_mps = {wind_mps:g}\nfrom_deg = {wind_from_deg:g}\n" if wind_mps else ""
    # what ArduPilot's SITL is (plane.parm NAVL1_PERIOD 15, ROLL_LIMIT_DEG 65, RLL2SRV_TCONST
    # 0.25; its pitot artifact and its spherical world), so that the dry run's read-back of the
    # vehicles finds the plan's assumptions true and keeps this r
    autopilot = (f"\n[autopilot]\nnavl1_period_s = 15\nsitl_pitot = true\nsitl_earth = true\n"
                 f"roll_limit_deg = 65\n"
                 f"roll_time_constant_s = 0.25\n"
                 f"compensate_radius = {'true' if compensate else 'false'}\n")
    return f'''# written by convoy_mav.lab.scenarios
name = "{name}"
description = "{description or name}"

[convoy]
lat_deg = {CONVOY[0]}
lon_deg = {CONVOY[1]}
ground_alt_m = {field_m:g}

[launch]
lat_deg = {LAUNCH[0]}
lon_deg = {LAUNCH[1]}
alt_amsl_m = {field_m:g}
heading_deg = 0.0

[sensor]
radius_m = {sensor_radius_m:.2f}

[aircraft]
count = {count}
autopilot = "ardupilot"
airspeed_mps = {airspeed_mps:g}
max_bank_deg = 35.0
tracking_margin_m = 30.0
altitude_m = 100.0
min_airspeed_mps = 18.0
max_airspeed_mps = 26.0
takeoff = true

[plan]
layout = "shared"
direction = "ccw"
min_separation_m = 50.0
handoff_margin_s = 0.0
{wind}{autopilot}'''


def cell_toml(cell: Cell, compensate: bool = True) -> str:
    """The matrix cell's scenario: r chosen so the plan's slack is the cell's (N = N_AIRCRAFT)."""
    from convoy_mav.plan import make_plan
    import tomllib

    from convoy_mav.scenario import parse_scenario

    def plan_for(r: float):
        return make_plan(parse_scenario(tomllib.loads(scenario_toml(
            cell.name, field_m=cell.field_m, sensor_radius_m=r, wind_mps=cell.wind_mps,
            wind_from_deg=cell.wind_from_deg, compensate=compensate))))

    R = plan_for(50.0).turn_radius_m
    # still air: N dwell / lap = N asin(r/R) / pi (eq. 23, 24)
    r = R * math.sin(min(math.pi / 2 - 1e-3, (1.0 + cell.slack) * math.pi / N_AIRCRAFT))
    for _ in range(20):            # wind shortens the dwell of the worst chord: adjust r to the plan's slack
        p = plan_for(r)
        got = slack_of(p)
        if p.n_aircraft == N_AIRCRAFT and abs(got - cell.slack) < 0.002:
            break
        r *= 1.0 + 0.5 * (cell.slack - got) / max(1.0 + got, 0.1)
    return scenario_toml(cell.name, field_m=cell.field_m, sensor_radius_m=r, wind_mps=cell.wind_mps,
                         wind_from_deg=cell.wind_from_deg, compensate=compensate,
                         description=f"fidelity matrix: field {cell.field_m:g} m, slack {cell.slack:.0%}, "
                                     f"wind {cell.wind_mps:g} m/s")


def slack_of(plan) -> float:
    """N * dwell / lap - 1 from the plan's handoff slack (s per handoff)."""
    if plan.handoff_slack_s is None:
        return math.inf
    return plan.handoff_slack_s * plan.n_aircraft / plan.lap_s


FIXTURE_FLIGHTS = {
    # one aircraft: take-off, climb-out, staging loiter, join, protection loiter; field elevations
    # the radius scaling depends on (sea level, 1,500 m, 2,500 m)
    "single-field0": dict(field_m=0.0, sensor_radius_m=70.0, count=1),
    "single-field1500": dict(field_m=1500.0, sensor_radius_m=70.0, count=1),
    "single-field2500": dict(field_m=2500.0, sensor_radius_m=70.0, count=1),
}
