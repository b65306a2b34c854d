"""Separation in every phase: the closest approach between airborne aircraft, in 3-D (pure, no I/O).

Two aircraft are separated when they are at least `min_horizontal_m` apart horizontally OR at
least `min_vertical_m` apart vertically (the scenario's [plan] min_separation_m and
min_vertical_separation_m). How close a pair comes is measured by the larger of the two ratios

    margin = max(horizontal / min_horizontal_m, vertical / min_vertical_m)

(separated when margin >= 1); the closest approach is the sample of least margin, and it is
reported with its horizontal and vertical metres. A min_vertical_m of 0 means vertical distance
separates nobody: only the horizontal ratio counts.

Only airborne aircraft count: an aircraft before its take-off slot (Flight.t_launch_s) stands on
the ground at its launch point, and during the take-off it is airborne once above
AIRBORNE_ALT_M. A pair's sample belongs to the phase of each of its two aircraft, so the closest
approach "in the hold" is the closest approach of any pair in which one aircraft was holding.

Phases of one aircraft (PHASES), as the plan's timeline has them (timeline.Flight) and as the
mission items' roles name them (export's plan.json timeline items):
    takeoff  launch -> take-off done (item role takeoff)
    climb    take-off done -> departure waypoint W, or -> staging arrival A when there is no W
             (role departure; staging_arrive without a departure item)
    transit  W -> A, at the transit layer (role staging_arrive after a departure item)
    hold     on the staging circle, A -> E (role staging)
    release  released from the hold, E -> join point J (role join)
    join     on the protection circle, before its first entry into the convoy disk (role circle)
    circle   on its slot, from its first entry on (role circle)
    landing  PX4's landing items (roles land_approach, land), and any later landing sequence

The launch area. With every aircraft leaving one launch point at T0 ([launch] interval_s = 0,
the lab's common start) no plan separates them there, so samples where either aircraft is
within `not_judged_within_m` (build.launch_clear_m) of its launch point are not judged; the
check says so. With a crew launch interval (interval_s > 0) every airborne sample is judged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

PHASES = ("takeoff", "climb", "transit", "hold", "release", "join", "circle", "landing")
GROUND = "ground"                # not a phase: standing at the launch point, not airborne
AIRBORNE_ALT_M = 5.0             # above this (relative to home) an aircraft taking off is airborne
PLAN_STEP_S = 0.1                # the plan's timeline is sampled this finely (22 m/s: 2.2 m per step)

# plan.json timeline item roles -> phase (staging_arrive and circle are refined, see role_phase)
ROLE_PHASE = {"takeoff": "takeoff", "departure": "climb", "staging_arrive": "transit",
              "staging": "hold", "join": "release", "circle": "circle",
              "land_approach": "landing", "land": "landing", "land_start": "landing"}


@dataclass(frozen=True)
class Approach:
    """The closest approach of one pair at one time (seconds after T0)."""

    pair: tuple[str, str]
    t_s: float
    phases: tuple[str, str]          # each aircraft's phase then, in pair order
    horizontal_m: float
    vertical_m: float
    margin: float                    # max(h / min_h, v / min_v): separated when >= 1

    @property
    def separated(self) -> bool:
        return self.margin >= 1.0

    @property
    def distance_m(self) -> float:
        return math.hypot(self.horizontal_m, self.vertical_m)

    def as_dict(self) -> dict:
        return {"pair": list(self.pair), "t_s": round(self.t_s, 2), "phases": list(self.phases),
                "horizontal_m": round(self.horizontal_m, 1), "vertical_m": round(self.vertical_m, 1),
                "separated": self.separated}

    def describe(self) -> str:
        """One line: who, when, in which phases, how far apart."""
        a, b = self.pair
        pa, pb = self.phases
        return (f"{a} ({pa}) and {b} ({pb}) at t = {self.t_s:.1f} s: {self.horizontal_m:.1f} m apart "
                f"horizontally, {self.vertical_m:.1f} m vertically")


@dataclass(frozen=True)
class SeparationCheck:
    """Closest approaches over a flight (the plan's timeline or flown telemetry)."""

    min_horizontal_m: float
    min_vertical_m: float
    not_judged_within_m: float       # of each aircraft's launch point (0: judged everywhere)
    closest: Approach | None         # None: never two aircraft airborne and judged together
    by_phase: dict[str, Approach | None] = field(default_factory=dict)
    t_from_s: float = 0.0            # the span looked at, seconds after T0
    t_to_s: float = 0.0

    @property
    def separated(self) -> bool:
        return self.closest is None or self.closest.separated

    @property
    def conflicts(self) -> list[tuple[str, Approach]]:
        """(phase, approach) of every phase whose closest approach is below the minimum."""
        return [(p, a) for p, a in self.by_phase.items() if a is not None and not a.separated]

    def rule(self) -> str:
        """The rule applied, in words."""
        vert = (f" or vertically >= {self.min_vertical_m:g} m" if self.min_vertical_m > 0 else "")
        where = (f"; not judged within {self.not_judged_within_m:.0f} m of the launch point (every aircraft "
                 f"leaves it at T0: [launch] interval_s = 0)" if self.not_judged_within_m > 0
                 else "; judged wherever both are airborne")
        return f"separated when horizontally >= {self.min_horizontal_m:g} m{vert}{where}"

    def as_dict(self) -> dict:
        return {"min_horizontal_m": self.min_horizontal_m, "min_vertical_m": self.min_vertical_m,
                "separated": self.separated,
                "closest": None if self.closest is None else self.closest.as_dict(),
                "by_phase": {p: (None if a is None else a.as_dict()) for p, a in self.by_phase.items()},
                "not_judged_within_m": round(self.not_judged_within_m, 1),
                "span_s": [round(self.t_from_s, 2), round(self.t_to_s, 2)],
                "rule": self.rule()}

    def summary_lines(self) -> list[str]:
        """Two lines for `plan` and the dry run's log: the closest approach, then per phase."""
        if self.closest is None:
            return [f"separation no two aircraft airborne together where judged ({self.rule()})"]
        verdict = "separated in every phase" if self.separated else "BELOW THE MINIMUM"
        per = ", ".join(f"{p} {'-' if a is None else f'{a.horizontal_m:.0f}/{a.vertical_m:.0f}'}"
                        for p, a in self.by_phase.items())
        return [f"separation {verdict}: closest {self.closest.describe()}",
                f"           per phase, closest horizontal/vertical m: {per} ({self.rule()})"]


def margins(horizontal_m: np.ndarray, vertical_m: np.ndarray, min_horizontal_m: float,
            min_vertical_m: float) -> np.ndarray:
    """max(h / min_h, v / min_v) elementwise; min_v <= 0: h / min_h alone."""
    m = np.asarray(horizontal_m, float) / max(min_horizontal_m, 1e-9)
    if min_vertical_m > 0:
        m = np.maximum(m, np.asarray(vertical_m, float) / min_vertical_m)
    return m


def closest_approaches(t_s: np.ndarray, names: list[str], pos: np.ndarray, airborne: np.ndarray,
                       phase: np.ndarray, *, min_horizontal_m: float, min_vertical_m: float,
                       judged: np.ndarray | None = None, not_judged_within_m: float = 0.0) -> SeparationCheck:
    """The closest approach overall and per phase, from sampled positions on one time grid.

    t_s (T,) seconds after T0; pos (N, T, 3): east, north, up metres (one vertical datum for
    all); airborne, judged (N, T) bool (judged None: all); phase (N, T) phase names. Samples
    where an aircraft is not airborne or not judged are skipped (NaN positions too)."""
    t_s = np.asarray(t_s, float)
    pos = np.asarray(pos, float)
    n = len(names)
    ok_one = np.asarray(airborne, bool) & np.isfinite(pos).all(axis=2)
    if judged is not None:
        ok_one &= np.asarray(judged, bool)
    phase = np.asarray(phase, dtype=object)
    best: dict[str, Approach | None] = {p: None for p in PHASES}
    closest: Approach | None = None
    for i in range(n):
        for j in range(i + 1, n):
            ok = ok_one[i] & ok_one[j]
            if not ok.any():
                continue
            d = pos[i] - pos[j]
            h = np.hypot(d[:, 0], d[:, 1])
            v = np.abs(d[:, 2])
            m = np.where(ok, margins(h, v, min_horizontal_m, min_vertical_m), np.inf)
            # equal margins (one ratio held while the other shrinks): the nearer in 3-D is closer
            score = np.where(ok, m + 1e-9 * np.hypot(h, v), np.inf)

            def at(k: int) -> Approach:
                return Approach((names[i], names[j]), float(t_s[k]), (str(phase[i][k]), str(phase[j][k])),
                                float(h[k]), float(v[k]), float(m[k]))

            k = int(np.argmin(score))
            if np.isfinite(score[k]) and (closest is None or score[k] < closest.margin + 1e-9 * closest.distance_m):
                closest = at(k)
            for p in PHASES:
                mp = np.where((phase[i] == p) | (phase[j] == p), score, np.inf)
                k = int(np.argmin(mp))
                if np.isfinite(mp[k]) and (best[p] is None or mp[k] < best[p].margin + 1e-9 * best[p].distance_m):
                    best[p] = at(k)
    # the phases someone flew (airborne) in the span; None for one with no pair judged in it
    flown = {str(p) for p in phase[np.asarray(airborne, bool)]} if n else set()
    best = {p: a for p, a in best.items() if p in flown}
    return SeparationCheck(min_horizontal_m=float(min_horizontal_m), min_vertical_m=float(min_vertical_m),
                           not_judged_within_m=float(not_judged_within_m), closest=closest, by_phase=best,
                           t_from_s=float(t_s[0]) if t_s.size else 0.0, t_to_s=float(t_s[-1]) if t_s.size else 0.0)


# --- the plan's timeline ----------------------------------------------------------------------

def flight_phases(f, t_s: np.ndarray) -> np.ndarray:
    """Each time's phase of a timeline.Flight (GROUND before its take-off slot)."""
    t = np.asarray(t_s, float)
    t_l = float(getattr(f, "t_launch_s", 0.0))
    first = f.entry_times_s[0] if f.entry_times_s else f.t_join_s
    out = np.full(t.shape, "circle", dtype=object)
    # assigned latest first, so each earlier boundary overwrites what lies before it
    out[t <= first] = "join"
    out[t <= f.t_join_s] = "release"
    out[t <= f.t_exit_s] = "hold"
    if f.departure is not None:
        out[t <= f.t_arrive_s] = "transit"
        out[t <= f.t_departure_s] = "climb"
    else:
        out[t <= f.t_arrive_s] = "climb"
    if f.t_takeoff_done_s > t_l:
        out[t <= f.t_takeoff_done_s] = "takeoff"
    out[t < t_l] = GROUND
    return out


def check_flights(flights, wind: tuple[float, float], *, min_horizontal_m: float, min_vertical_m: float,
                  t_end_s: float, not_judged_within_m: float = 0.0, step_s: float = PLAN_STEP_S) -> SeparationCheck:
    """The timeline's closest approaches over [0, t_end_s] (timeline.Flight positions, relative
    altitudes on one home)."""
    flights = list(flights)
    t = np.arange(0.0, t_end_s + 0.5 * step_s, step_s)
    pos = np.stack([f.position(t, wind) for f in flights]) if flights else np.zeros((0, t.size, 3))
    phase = np.stack([flight_phases(f, t) for f in flights]) if flights else np.zeros((0, t.size), object)
    airborne = (phase != GROUND) & ((pos[:, :, 2] > AIRBORNE_ALT_M) | (phase != "takeoff"))
    judged = None
    if not_judged_within_m > 0:
        launch = np.array([f.launch for f in flights], float).reshape(-1, 1, 2)
        judged = np.hypot(*(pos[:, :, :2] - launch).transpose(2, 0, 1)) > not_judged_within_m
    return closest_approaches(t, [f.name for f in flights], pos, airborne, phase,
                              min_horizontal_m=min_horizontal_m, min_vertical_m=min_vertical_m,
                              judged=judged, not_judged_within_m=not_judged_within_m)


def _get(obj, path: str, default=None):
    for part in path.split("."):
        if obj is None or not hasattr(obj, part):
            return default
        obj = getattr(obj, part)
    return default if obj is None else obj


def launch_interval_s(plan) -> float:
    """The crew's launch interval ([launch] interval_s; 0: everyone at T0)."""
    v = getattr(plan, "launch_interval_s", None)
    if v is None:
        v = _get(plan.scenario, "launch.interval_s", 0.0)
    return float(v or 0.0)


def min_vertical_separation_m(plan) -> float:
    return float(_get(plan.scenario, "plan.min_vertical_separation_m", 30.0))


def plan_separation(plan, fleet) -> SeparationCheck:
    """The plan's check: every pair through every phase up to a lap after the last first entry.
    With interval_s = 0 (and no aircraft given a later take-off slot) the launch area,
    build.launch_clear_m, is not judged."""
    from convoy_mav.missions.build import launch_clear_m

    opts = fleet.options
    flights = list(fleet.flights)
    staggered = launch_interval_s(plan) > 0 or any(getattr(f, "t_launch_s", 0.0) > 0 for f in flights)
    clear = 0.0 if staggered or len(flights) < 2 else launch_clear_m(plan, opts)
    last = max((f.entry_times_s[0] if f.entry_times_s else f.t_join_s) for f in flights)
    return check_flights(flights, (opts.wind_e_mps, opts.wind_n_mps), min_horizontal_m=opts.min_separation_m,
                         min_vertical_m=min_vertical_separation_m(plan), t_end_s=last + fleet.lap_s,
                         not_judged_within_m=clear)
