"""Scenarios of the lab: the fidelity matrix and the fixture flights, written as scenario TOML.

All launch at ArduPilot SITL's default home (CMAC, Canberra) with the convoy 1.5 km north-east,
like missions/default.toml, but at a chosen field elevation (launch point and convoy ground
alike), timing slack and wind. "Timing slack" is the fraction of a lap by which the fleet's
dwells overlap: N * dwell / lap - 1 (0.02: every handoff overlaps by 2 % of the entry spacing).
N is the paper's (eq. 24) with no handoff margin and no stated flown-radius error, so the plan has
no spare aircraft: what the matrix measures is whether the missions hold that thin a margin.
That matrix is one geometry (convoy north-east, runway north, every aircraft at T0).

The randomized matrix (`random_cells(seed, k)`, `random_cell_toml`) flies what a crew meets:
per cell, drawn with `random.Random(seed)`, the convoy's bearing (0-360 deg) and distance
(800-3,000 m) from the launch point, the runway heading (a random one, or the plan's pick: into
the wind), cw or ccw, a sensor radius that makes the paper's N 3-6 and a fleet of N or N + 1,
the crew's launch interval (30-120 s, [launch] interval_s), one aircraft launched up to 120 s late
(the dry run's late_s), the wind (from 0-360 deg, 0-7 m/s) and the field elevation (0-2,500 m).
Cell k of a seed is the same whatever the number of cells asked for; its name says both
(`rnd<seed>-<k>`).
"""

from __future__ import annotations

import math
import random
from dataclasses import asdict, dataclass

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
                  description: str = "", compensate: bool = True, convoy: tuple[float, float] = CONVOY,
                  heading_deg: float | None = 0.0, interval_s: float = 0.0, direction: str = "ccw",
                  handoff_margin_s: float = 0.0) -> str:
    """A lab scenario (ArduPlane SITL's [autopilot] keys, the launch at CMAC). heading_deg None:
    no [launch] heading_deg, the plan picks the runway (into the wind from 2 m/s) and says so."""
    wind = f"\n[wind]\nspeed_mps = {wind_mps:g}\nfrom_deg = {wind_from_deg:g}\n" if wind_mps else ""
    launch_extra = "" if heading_deg is None else f"heading_deg = {float(heading_deg):.1f}\n"
    if interval_s:
        launch_extra += f"interval_s = {interval_s:g}\n"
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
lat_deg = {convoy[0]:.7f}
lon_deg = {convoy[1]:.7f}
ground_alt_m = {field_m:g}

[launch]
lat_deg = {LAUNCH[0]}
lon_deg = {LAUNCH[1]}
alt_amsl_m = {field_m:g}
{launch_extra}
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
direction = "{direction}"
min_separation_m = 50.0
handoff_margin_s = {handoff_margin_s:g}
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


# --- the randomized matrix ---------------------------------------------------------------------

BEARING_DEG = (0.0, 360.0)          # of the convoy from the launch point
DISTANCE_M = (800.0, 3000.0)
INTERVAL_S = (30.0, 120.0)          # the crew's launch cadence
LATE_S = (0.0, 120.0)               # one aircraft launched this much after its slot
WIND_MPS = (0.0, 7.0)
FIELD_M = (0.0, 2500.0)
N_RANGE = (3, 6)                    # the paper's N (eq. 24) the sensor radius is chosen for
SLACK = (0.06, 0.25)                # timing slack N dwell / lap - 1 drawn for N (capped below N/(N-1) - 1)
RANDOM_HANDOFF_MARGIN_S = 1.0       # as the bundled default: every handoff overlaps by 1 s


@dataclass(frozen=True)
class RandomCell:
    """One cell of the randomized matrix: what the crew meets, drawn from the seed."""

    seed: int
    index: int
    convoy_bearing_deg: float       # compass, from the launch point
    convoy_distance_m: float
    runway_heading_deg: float | None   # None: the plan's pick (into the wind; below 2 m/s toward the convoy)
    direction: str                  # "cw" | "ccw"
    n_target: int                   # the paper's N the sensor radius is chosen for
    spare: bool                     # a fleet of N + 1
    slack: float                    # timing slack aimed at for N (the sensor radius follows)
    interval_s: float               # [launch] interval_s
    late_index: int                 # which aircraft (0-based, crew order) launches late
    late_s: float
    wind_mps: float
    wind_from_deg: float
    field_m: float                  # field elevation, metres AMSL (launch and convoy ground)

    @property
    def name(self) -> str:
        return f"rnd{self.seed}-{self.index:02d}"

    @property
    def count(self) -> int:
        return self.n_target + (1 if self.spare else 0)

    @property
    def late_aircraft(self) -> str:
        """The late aircraft's name (the scenario's default names uav1..uavK)."""
        return f"uav{self.late_index + 1}"

    @property
    def late(self) -> dict[str, float]:
        """The dry run's late_s ({} when the draw is under a second)."""
        return {self.late_aircraft: self.late_s} if self.late_s >= 1.0 else {}

    @property
    def convoy_latlon(self) -> tuple[float, float]:
        from convoy_mav.geo import enu2geodetic

        b = math.radians(self.convoy_bearing_deg)
        lat, lon, _ = enu2geodetic(self.convoy_distance_m * math.sin(b), self.convoy_distance_m * math.cos(b), 0.0,
                                   LAUNCH[0], LAUNCH[1], 0.0, earth="ardupilot")
        return lat, lon

    def describe(self) -> str:
        rw = ("plan's pick (into the wind from 2 m/s, else toward the convoy)" if self.runway_heading_deg is None else f"{self.runway_heading_deg:.0f} deg")
        return (f"{self.name}: convoy {self.convoy_distance_m:.0f} m at {self.convoy_bearing_deg:.0f} deg, runway {rw}, "
                f"{self.direction}, N {self.n_target}{' + 1 spare' if self.spare else ''}, every {self.interval_s:.0f} s, "
                f"{self.late_aircraft} {self.late_s:.0f} s late, wind {self.wind_mps:.1f} m/s from "
                f"{self.wind_from_deg:.0f} deg, field {self.field_m:.0f} m")

    def as_dict(self) -> dict:
        return asdict(self) | {"name": self.name, "count": self.count, "late_aircraft": self.late_aircraft}


def random_cells(seed: int, k: int) -> list[RandomCell]:
    """The first k cells of the seed's randomized matrix (cell i is the same for every k > i)."""
    rng = random.Random(seed)
    out = []
    for i in range(k):
        # a fixed number of draws per cell, in a fixed order
        u = [rng.random() for _ in range(12)]
        n = N_RANGE[0] + min(N_RANGE[1] - N_RANGE[0], int(u[4] * (N_RANGE[1] - N_RANGE[0] + 1)))
        spare = u[5] < 0.5
        hi = min(SLACK[1], 0.7 * (n / (n - 1) - 1.0))
        count = n + (1 if spare else 0)
        out.append(RandomCell(
            seed=seed, index=i,
            convoy_bearing_deg=round(BEARING_DEG[0] + u[0] * (BEARING_DEG[1] - BEARING_DEG[0]), 1) % 360.0,
            convoy_distance_m=round(DISTANCE_M[0] + u[1] * (DISTANCE_M[1] - DISTANCE_M[0])),
            runway_heading_deg=None if u[2] < 0.5 else round(u[3] * 360.0) % 360.0,
            direction="cw" if u[6] < 0.5 else "ccw",
            n_target=n, spare=spare,
            slack=round(SLACK[0] + u[7] * (hi - SLACK[0]), 3),
            interval_s=float(round(INTERVAL_S[0] + u[8] * (INTERVAL_S[1] - INTERVAL_S[0]))),
            late_index=min(count - 1, int(u[9] * count)),
            late_s=float(round(LATE_S[0] + u[10] * (LATE_S[1] - LATE_S[0]))),
            wind_mps=round(WIND_MPS[0] + u[11] * (WIND_MPS[1] - WIND_MPS[0]), 1),
            wind_from_deg=float(round(rng.random() * 360.0) % 360),
            field_m=float(round(FIELD_M[0] + rng.random() * (FIELD_M[1] - FIELD_M[0]))),
        ))
    return out


def random_cell_toml(cell: RandomCell, compensate: bool = True) -> str:
    """The random cell's scenario: the sensor radius chosen so that the plan needs the cell's N
    (aiming at its slack), the fleet N or N + 1."""
    from convoy_mav.plan import make_plan
    import tomllib

    from convoy_mav.errors import ConvoyMavError
    from convoy_mav.scenario import parse_scenario

    def text(r: float, count: int) -> str:
        return scenario_toml(
            cell.name, field_m=cell.field_m, sensor_radius_m=r, count=count, wind_mps=cell.wind_mps,
            wind_from_deg=cell.wind_from_deg, compensate=compensate, convoy=cell.convoy_latlon,
            heading_deg=cell.runway_heading_deg, interval_s=cell.interval_s, direction=cell.direction,
            handoff_margin_s=RANDOM_HANDOFF_MARGIN_S, description=f"randomized matrix: {cell.describe()}")

    def n_for(r: float):
        try:
            p = make_plan(parse_scenario(tomllib.loads(text(r, cell.count))))
        except ConvoyMavError:
            return None, None
        return p.n_required, p

    R = make_plan(parse_scenario(tomllib.loads(text(50.0, cell.count)))).turn_radius_m
    n = cell.n_target
    r = R * math.sin(min(math.pi / 2 - 1e-3, (1.0 + cell.slack) * math.pi / n))
    # the margin, the wind and the flown-radius error move N: walk r until the plan needs N
    lo, hi = None, None
    for _ in range(40):
        got, _p = n_for(r)
        if got == n:
            break
        if got is None or got < n:        # too few needed: the disk is too wide
            hi = r
        else:
            lo = r
        r = 0.5 * (lo + hi) if lo is not None and hi is not None else (r * 0.93 if lo is None else r * 1.07)
    else:
        raise ValueError(f"{cell.name}: no sensor radius makes the plan need {n} aircraft (R {R:.1f} m)")
    return text(round(r, 2), cell.count)


def relief_cell_toml(cell: RandomCell, watch_s: float = 900.0) -> str:
    """The random cell's scenario with a watch of `watch_s` seconds and batteries that give every
    slot one relief in flight (issue 18): the endurance is the longest flight to the slot and home,
    plus somewhat more than half the watch on station and the crew's launches of every slot (so a
    relief stays to the end), the turnaround longer than the watch (each relief an airframe of its
    own). The cell's late launch is not part of it (a relief is launched by `start`, on its time)."""
    import tomllib

    from convoy_mav.missions.build import build_missions
    from convoy_mav.missions.relief_brief import PHASING_LAPS, _home_s
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import parse_scenario

    base = random_cell_toml(cell)
    plan = make_plan(parse_scenario(tomllib.loads(base)))
    fleet = build_missions(plan, timing="release")[0]
    to_slot = max(f.entry_times_s[0] - f.t_launch_s for f in fleet.flights) + PHASING_LAPS * plan.lap_s
    home = max(_home_s(plan, f) for f in fleet.flights)
    endurance = round(to_slot + home + 0.6 * watch_s + len(fleet.flights) * cell.interval_s)
    text = base.replace("[aircraft]\n", f"[aircraft]\nendurance_s = {endurance:.0f}\n", 1)
    text = text.replace("[plan]\n", f"[plan]\nwatch_s = {watch_s:.0f}\n", 1) if "[plan]\n" in text \
        else text + f"\n[plan]\nwatch_s = {watch_s:.0f}\n"
    return text.replace("[launch]\n", f"[launch]\nturnaround_s = {max(1800.0, 2 * watch_s):.0f}\n", 1)
