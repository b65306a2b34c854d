"""The start schedule and the planned point on each circle, from plan.json.

Times are seconds after T0, the common mission start (plan.json `schedule[].start_s` counts from
it, and so do `release_s` and `first_entry_s`). Circle time 0 is T0 + `missions.t_entry_s`, where
each aircraft is at `phase_rad` (angle about its circle's centre, ENU, CCW from east); the planned
angle then advances at the circle's (wind-aware) rate, or at the lap actually flown once
`Track.retime` is told it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from convoy_mav.errors import LinkError
from convoy_mav.geo import earth_of, geodetic2enu

TWO_PI = 2.0 * math.pi


def _wrap_pi(a: float) -> float:
    return (a + math.pi) % TWO_PI - math.pi


@dataclass(frozen=True)
class AircraftTiming:
    """One aircraft's circle and schedule, from plan.json. Times are seconds after T0 (the
    common mission start)."""

    name: str
    sysid: int
    autopilot: str
    center_lat_deg: float
    center_lon_deg: float
    radius_m: float
    direction: int              # +1 CCW, -1 CW (seen from above)
    airspeed_mps: float
    phase_rad: float            # angle about the centre at circle time 0 (= T0 + t_entry_s)
    start_s: float              # when to put it in AUTO and start it
    release_s: float | None     # form (b): when to release it from its staging hold
    release_seq: int | None     # ... by setting this item current (the join waypoint)
    first_entry_s: float | None  # planned first entry into the convoy disk
    airspeed_min_mps: float
    airspeed_max_mps: float
    anchor_t_s: float | None = None    # timeline: first entry, s after T0 ...
    anchor_rad: float | None = None    # ... at this angle about the centre
    circle_seq: int | None = None      # mission item of the protection-circle loiter (timeline)
    lap_flown_s: float | None = None   # timeline: lap of the circle the autopilot will fly
    earth: str = "wgs84"               # the plan's geodesy (geo.earth_of): how lat/lon map to metres


@dataclass(frozen=True)
class FleetTiming:
    timing: str                  # "mission" (a): holds end by themselves; "release" (b): ground releases
    lap_s: float
    t_entry_s: float             # circle time 0, seconds after T0
    aircraft: tuple[AircraftTiming, ...]
    wind_e_mps: float = 0.0
    wind_n_mps: float = 0.0
    convoy_lat_deg: float | None = None
    convoy_lon_deg: float | None = None
    convoy_radius_m: float | None = None


def _need(d: dict, key: str, where: str):
    if d.get(key) is None:
        raise LinkError(f"plan.json: {where}.{key} missing; expected a plan written by `convoy-mav plan --out`")
    return d[key]


def _timeline_anchor(ac: dict, earth: str) -> dict:
    """First entry (time, angle), flown lap and circle item from the aircraft's mission timeline."""
    timeline = ac.get("timeline") or {}
    circle = [it["seq"] for it in timeline.get("items") or [] if it.get("role") == "circle"]
    out = {"circle_seq": int(circle[0])} if circle else {}
    entries = timeline.get("entry_times_s") or []
    if len(entries) < 2 or ac.get("entry_lat_deg") is None:
        return out
    e, n, _ = geodetic2enu(float(ac["entry_lat_deg"]), float(ac["entry_lon_deg"]), 0.0,
                           float(ac["center_lat_deg"]), float(ac["center_lon_deg"]), 0.0, earth=earth)
    return out | {"anchor_t_s": float(entries[0]), "anchor_rad": math.atan2(n, e) % TWO_PI,
                  "lap_flown_s": float(entries[1]) - float(entries[0])}


def timing_from_plan(plan: dict, mapping: dict[str, int]) -> FleetTiming:
    """Circles and the release schedule from plan.json (as export.plan_document writes it)."""
    missions = plan.get("missions") or {}
    timing = missions.get("timing", "mission")
    sched = {r["name"]: r for r in plan.get("schedule") or [] if "name" in r}
    sc_ac = ((plan.get("scenario") or {}).get("aircraft") or {})
    earth = earth_of(plan)
    out = []
    for i, ac in enumerate(plan.get("aircraft", [])):
        where = f"aircraft[{i}]"
        v = float(_need(ac, "airspeed_mps", where))
        r = sched.get(ac["name"], {})
        d = ac.get("direction", plan.get("direction", "ccw"))
        out.append(AircraftTiming(
            name=ac["name"], sysid=mapping[ac["name"]], autopilot=ac["autopilot"],
            center_lat_deg=float(_need(ac, "center_lat_deg", where)),
            center_lon_deg=float(_need(ac, "center_lon_deg", where)),
            radius_m=float(_need(ac, "radius_m", where)),
            direction=1 if d == "ccw" else -1, airspeed_mps=v,
            phase_rad=float(_need(ac, "phase_rad", where)),
            start_s=float(r.get("start_s") or 0.0),
            release_s=float(r["release_s"]) if timing == "release" and r.get("release_s") is not None else None,
            release_seq=int(r["release_seq"]) if timing == "release" and r.get("release_seq") is not None else None,
            first_entry_s=float(r["first_entry_s"]) if r.get("first_entry_s") is not None else None,
            airspeed_min_mps=float(ac.get("airspeed_min_mps") or sc_ac.get("min_airspeed_mps") or 0.9 * v),
            airspeed_max_mps=float(ac.get("airspeed_max_mps") or sc_ac.get("max_airspeed_mps") or 1.1 * v),
            earth=earth, **_timeline_anchor(ac, earth)))
    if not out:
        raise LinkError("plan.json: aircraft list is empty")
    lap_s = float(_need(plan, "lap_s", "plan"))
    wind = plan.get("wind") or {}
    we = wn = 0.0
    if wind and wind.get("speed_mps"):
        spd = float(wind["speed_mps"])
        frm = math.radians(float(wind.get("from_deg", 0.0)))
        we, wn = -spd * math.sin(frm), -spd * math.cos(frm)     # air moves toward from + 180 deg
    t_entry = float(missions.get("t_entry_s", 0.0))
    return FleetTiming(timing, lap_s, t_entry, tuple(out), we, wn, plan.get("convoy_lat_deg"),
                       plan.get("convoy_lon_deg"), plan.get("sensor_radius_m"))


class Track:
    """Planned angle vs mission time on one circle, wind-aware through the planner's CircleTrack.

    Anchored where the plan says the aircraft is: at circle time 0 (T0 + t_entry_s) at
    `phase_rad`, turning at the plan's lap; or, when plan.json carries the mission timeline
    (its first entries into the convoy disk, computed for the radius the autopilot will really
    fly), at its first entry point at its first entry time, turning at the timeline's lap."""

    def __init__(self, a: AircraftTiming, ft: FleetTiming):
        self.a = a
        self.anchor_t_s = a.anchor_t_s if a.anchor_t_s is not None else ft.t_entry_s
        self.anchor_rad = a.anchor_rad if a.anchor_rad is not None else a.phase_rad
        self._ct = None
        lap = ft.lap_s
        if ft.wind_e_mps or ft.wind_n_mps:
            from convoy_mav.planner.wind import CircleTrack
            self._ct = CircleTrack(0.0, 0.0, a.radius_m, a.direction, a.airspeed_mps, ft.wind_e_mps,
                                   ft.wind_n_mps)
            lap = self._ct.lap_s
        self.lap_s = a.lap_flown_s or lap
        self._stretch = self.lap_s / lap       # flown lap / modelled lap (a bigger flown circle)

    def retime(self, lap_s: float, at_t_s: float) -> None:
        """Fly on at a lap of `lap_s` seconds (the lap measured in flight) from `at_t_s` (s after
        T0) on: the planned angle stays continuous at `at_t_s`. Re-timing every aircraft at the
        same instant and to the same lap keeps their planned angular spacing, so the entry
        spacing becomes lap_s / N in time."""
        if not (lap_s > 0 and math.isfinite(lap_s)):
            raise ValueError(f"retime: lap_s {lap_s}; expected a finite lap > 0 s")
        angle = self.planned_angle(at_t_s)
        self.anchor_t_s, self.anchor_rad = at_t_s, angle
        self._stretch *= lap_s / self.lap_s
        self.lap_s = lap_s

    def planned_angle(self, t_s: float) -> float:
        """Planned angle (rad, ENU) `t_s` seconds after T0."""
        dt = t_s - self.anchor_t_s
        if self._ct is not None:
            return self._ct.angle_after(self.anchor_rad, dt / self._stretch)
        return (self.anchor_rad + self.a.direction * TWO_PI * dt / self.lap_s) % TWO_PI

    def ahead_s(self, actual_angle: float, t_s: float) -> float:
        """Seconds the aircraft is ahead (+) / behind (-) of its planned point on the circle."""
        planned = self.planned_angle(t_s)
        sweep = _wrap_pi(self.a.direction * (actual_angle - planned))
        if self._ct is not None:
            if sweep >= 0:
                return self._ct.time_s(planned, sweep) * self._stretch
            return -self._ct.time_s(actual_angle, -sweep) * self._stretch
        return sweep / TWO_PI * self.lap_s
