"""Coordinated start and phase keeping (paper section IV: the i-th UAV enters the convoy circle
at i*lap/N, kept "by slowing down and speeding up with respect to the other UAVs").

Time: everything runs in VEHICLE time, read from the vehicles' own `time_boot_ms` (SYSTEM_TIME,
GLOBAL_POSITION_INT, ...), so a fake fleet sped up X times and real aircraft are driven by the
same code; `time_scale` overrides the estimate (vehicle seconds per wall second).

Plan time t: the plan's t = 0 is the one `phase_rad` (angle about each circle's centre, ENU, CCW
from east) and `entry_offset_s` refer to. Each aircraft is released at plan time `release_s`
(plan.json's release schedule; its entry offset when there is none). Mission time starts at the
earliest release, so plan time = mission time + min(release_s).

Start action per autopilot at release time:
- on the ground (disarmed): ArduPlane: MAV_CMD_DO_SET_MODE AUTO (custom mode 10) then
  MAV_CMD_COMPONENT_ARM_DISARM (ArduPlane starts the mission when armed in AUTO); PX4: arm,
  then MAV_CMD_MISSION_START (300), which switches to AUTO.MISSION.
- already flying and holding (plan gives `hold_seq`, its staging LOITER_UNLIM): MISSION_SET_CURRENT
  to the item after the hold, in AUTO.
Phase error is a time: dt_ahead_s = how many seconds the aircraft is ahead of its planned
position along its circle (wind-aware when the plan carries wind). --keep-phase commands
v = v_nom * (1 - dt_ahead_s / horizon_s), clamped to the aircraft's airspeed limits and to
+-max_speed_change of v_nom, with MAV_CMD_DO_CHANGE_SPEED (178, speed type 0 = airspeed).
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from convoy_mav.errors import ConvoyMavError, LinkError
from convoy_mav.geo import distance_m, geodetic2enu
from convoy_mav.link.connection import (DIALECT_AUTOPILOT, GroundStation, Link, VehicleInfo)
from convoy_mav.link.errors import PrecheckError
from convoy_mav.link.protocol import MissionClient, Timeouts
from convoy_mav.link.upload import load_plan_missions, resolve_mapping

TWO_PI = 2.0 * math.pi
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_MISSION_START = 300
MAV_CMD_DO_CHANGE_SPEED = 178
ARDUPLANE_AUTO = 10
PX4_AUTO_MISSION = (4 << 16) | (4 << 24)     # main mode AUTO, sub mode MISSION
_TIME_MSGS = ("SYSTEM_TIME", "GLOBAL_POSITION_INT", "ATTITUDE", "LOCAL_POSITION_NED")


def _wrap_pi(a: float) -> float:
    return (a + math.pi) % TWO_PI - math.pi


@dataclass(frozen=True)
class AircraftTiming:
    """One aircraft's circle and timing from plan.json."""

    name: str
    sysid: int
    autopilot: str
    center_lat_deg: float
    center_lon_deg: float
    radius_m: float
    direction: int              # +1 CCW, -1 CW (seen from above)
    airspeed_mps: float
    phase_rad: float            # angle about the centre at plan t = 0 (ENU, CCW from east)
    entry_offset_s: float       # first entry into the convoy disk, plan time
    release_s: float            # when to start/release it, plan time
    airspeed_min_mps: float
    airspeed_max_mps: float
    hold_seq: int | None = None  # staging LOITER_UNLIM item, if the mission has one


@dataclass(frozen=True)
class FleetTiming:
    lap_s: float
    aircraft: tuple[AircraftTiming, ...]
    wind_e_mps: float = 0.0
    wind_n_mps: float = 0.0
    convoy_lat_deg: float | None = None
    convoy_lon_deg: float | None = None
    convoy_radius_m: float | None = None

    @property
    def t0_plan_s(self) -> float:
        return min(a.release_s for a in self.aircraft)


def _get(d: dict, *keys, default=None):
    for k in keys:
        if k in d and d[k] is not None:
            return d[k]
    return default


def _latlon(d: dict, prefix: str = "") -> tuple[float | None, float | None]:
    sub = d.get(prefix) if prefix else d
    if isinstance(sub, dict):
        return (_get(sub, "lat_deg", "lat"), _get(sub, "lon_deg", "lon"))
    return (_get(d, f"{prefix}_lat_deg", f"{prefix}_lat"), _get(d, f"{prefix}_lon_deg", f"{prefix}_lon"))


def timing_from_plan(plan: dict, mapping: dict[str, int]) -> FleetTiming:
    """Read circles and the release schedule from plan.json (tolerant of nesting: a `circle`
    sub-object or flat `center_lat_deg` fields)."""
    releases: dict[str, float] = {}
    sched = _get(plan, "release_schedule", "releases", "schedule", default=[])
    if isinstance(sched, dict):
        sched = [{"name": k, "release_s": v} for k, v in sched.items()]
    for r in sched or []:
        t = _get(r, "release_s", "release_offset_s", "t_s", "offset_s")
        if t is not None:
            releases[r["name"]] = float(t)
    lap_s = float(_get(plan, "lap_s", default=0.0) or 0.0)
    out = []
    for ac in plan.get("aircraft", []):
        c = ac.get("circle", ac)
        lat, lon = _latlon(c, "center")
        if lat is None:
            lat, lon = _get(c, "center_lat_deg", "lat_deg"), _get(c, "center_lon_deg", "lon_deg")
        if lat is None or lon is None:
            raise LinkError(f"plan.json: aircraft {ac.get('name')!r} has no circle centre lat/lon")
        d = _get(c, "direction", default="ccw")
        direction = (1 if d in ("ccw", 1, "+1") else -1) if not isinstance(d, (int, float)) else (1 if d > 0 else -1)
        v = float(_get(c, "airspeed_mps", default=_get(ac, "airspeed_mps", default=20.0)))
        vmin = float(_get(ac, "airspeed_min_mps", "min_airspeed_mps", default=v * 0.85))
        vmax = float(_get(ac, "airspeed_max_mps", "max_airspeed_mps", default=v * 1.15))
        entry = float(_get(ac, "entry_offset_s", default=_get(c, "entry_offset_s", default=0.0)))
        out.append(AircraftTiming(
            name=ac["name"], sysid=mapping[ac["name"]], autopilot=ac["autopilot"],
            center_lat_deg=float(lat), center_lon_deg=float(lon),
            radius_m=float(_get(c, "radius_m")), direction=direction, airspeed_mps=v,
            phase_rad=float(_get(c, "phase_rad", default=_get(ac, "phase_rad", default=0.0))),
            entry_offset_s=entry, release_s=releases.get(ac["name"], entry),
            airspeed_min_mps=vmin, airspeed_max_mps=vmax,
            hold_seq=_get(ac, "hold_seq", "staging_hold_seq")))
    if not lap_s > 0 and out:
        lap_s = TWO_PI * out[0].radius_m / out[0].airspeed_mps
    wind = plan.get("wind") or {}
    we = wn = 0.0
    if wind:
        spd = float(_get(wind, "speed_mps", default=0.0))
        frm = math.radians(float(_get(wind, "from_deg", default=0.0)))
        we, wn = -spd * math.sin(frm), -spd * math.cos(frm)     # air moves toward from+180
    cv = plan.get("convoy") or {}
    clat, clon = _latlon(cv) if cv else (None, None)
    return FleetTiming(lap_s, tuple(out), we, wn, clat, clon,
                       _get(cv, "radius_m", "r_m") if cv else None)


class _Track:
    """Planned angle vs time on one circle; wind-aware through the planner's CircleTrack."""

    def __init__(self, a: AircraftTiming, ft: FleetTiming):
        self.a = a
        self.lap_s = ft.lap_s
        self._ct = None
        if ft.wind_e_mps or ft.wind_n_mps:
            from convoy_mav.planner.wind import CircleTrack
            self._ct = CircleTrack(0.0, 0.0, a.radius_m, a.direction, a.airspeed_mps, ft.wind_e_mps,
                                   ft.wind_n_mps)
            self.lap_s = self._ct.lap_s

    def planned_angle(self, t_plan_s: float) -> float:
        if self._ct is not None:
            return self._ct.angle_after(self.a.phase_rad, t_plan_s)
        return (self.a.phase_rad + self.a.direction * TWO_PI * t_plan_s / self.lap_s) % TWO_PI

    def ahead_s(self, actual_angle: float, t_plan_s: float) -> float:
        """Seconds the aircraft is ahead (+) / behind (-) of its planned point on the circle."""
        planned = self.planned_angle(t_plan_s)
        sweep = _wrap_pi(self.a.direction * (actual_angle - planned))
        if self._ct is not None:
            if sweep >= 0:
                return self._ct.time_s(planned, sweep)
            return -self._ct.time_s(actual_angle, -sweep)
        return sweep / TWO_PI * self.lap_s


class VehicleClock:
    """Vehicle seconds now, from the newest time_boot_ms, extrapolated at the measured rate."""

    def __init__(self, link: Link, sysid: int, time_scale: float | None):
        self.link, self.sysid = link, sysid
        self.fixed_scale = time_scale
        self._first: tuple[float, float] | None = None
        self._rate = time_scale or 1.0

    def _sample(self) -> tuple[float, float] | None:
        best = None
        for m in _TIME_MSGS:
            msg = self.link.latest(self.sysid, m)
            t = self.link.latest_time(self.sysid, m)
            if msg is None or t is None:
                continue
            boot_s = getattr(msg, "time_boot_ms", 0) / 1000.0
            if best is None or t > best[0]:
                best = (t, boot_s)
        return best

    def now_s(self) -> float | None:
        s = self._sample()
        if s is None:
            return None
        wall, boot = s
        if self._first is None:
            self._first = s
        elif self.fixed_scale is None and wall - self._first[0] > 1.0:
            self._rate = max(1e-3, (boot - self._first[1]) / (wall - self._first[0]))
        return boot + (time.monotonic() - wall) * self._rate

    @property
    def rate(self) -> float:
        return self._rate


@dataclass
class AircraftStatus:
    name: str
    sysid: int
    released: bool = False
    release_mission_s: float | None = None
    ahead_s: float | None = None
    radial_error_m: float | None = None
    speed_cmd_mps: float | None = None
    entries_plan_s: list[float] = field(default_factory=list)   # convoy-disk entries (plan time)
    error: str = ""
    _inside: bool = False


@dataclass
class StartReport:
    statuses: list[AircraftStatus]
    lap_s: float
    planned_entry_offsets_s: dict[str, float]
    samples: list[dict] = field(default_factory=list)   # per tick: plan time and ahead_s per name

    def entry_spacing(self) -> list[tuple[str, str, float, float]]:
        """(a, b, planned_s, measured_s) between consecutive first entries into the convoy disk."""
        order = sorted(self.statuses, key=lambda s: self.planned_entry_offsets_s[s.name])
        out = []
        for a, b in zip(order, order[1:]):
            if a.entries_plan_s and b.entries_plan_s:
                out.append((a.name, b.name,
                            self.planned_entry_offsets_s[b.name] - self.planned_entry_offsets_s[a.name],
                            b.entries_plan_s[0] - a.entries_plan_s[0]))
        return out


def _start_one(client: MissionClient, info: VehicleInfo, a: AircraftTiming) -> None:
    """Put one aircraft in AUTO and start it (or release it from its hold)."""
    if info.armed and a.hold_seq is not None:
        client.set_current(a.hold_seq + 1)
        return
    if a.autopilot == "ardupilot":
        client.command(MAV_CMD_DO_SET_MODE, (1, ARDUPLANE_AUTO), "MAV_CMD_DO_SET_MODE AUTO")
        if not info.armed:
            client.command(MAV_CMD_COMPONENT_ARM_DISARM, (1,), "MAV_CMD_COMPONENT_ARM_DISARM arm")
    else:
        if not info.armed:
            client.command(MAV_CMD_COMPONENT_ARM_DISARM, (1,), "MAV_CMD_COMPONENT_ARM_DISARM arm")
        client.command(MAV_CMD_MISSION_START, (0, 0), "MAV_CMD_MISSION_START")


def change_speed(client: MissionClient, airspeed_mps: float) -> None:
    client.command(MAV_CMD_DO_CHANGE_SPEED, (0, airspeed_mps, -1), "MAV_CMD_DO_CHANGE_SPEED", retries=2)


def format_status(t_plan_s: float, statuses: list[AircraftStatus], spacing: list[str]) -> str:
    parts = [f"t={t_plan_s:8.1f}s"]
    for s in statuses:
        if s.error:
            parts.append(f"{s.name}: ERROR")
        elif not s.released:
            parts.append(f"{s.name}: waiting")
        elif s.ahead_s is None:
            parts.append(f"{s.name}: en route")
        else:
            v = f" v={s.speed_cmd_mps:.1f}" if s.speed_cmd_mps is not None else ""
            parts.append(f"{s.name}: {s.ahead_s:+6.1f}s{v}")
    if spacing:
        parts.append("spacing " + " ".join(spacing))
    return " | ".join(parts)


def start_fleet(plan_dir: str | Path, connections: list[str], *, sysid_map: dict[str, int] | None = None,
                signing_key: bytes | None = None, duration_s: float | None = None,
                keep_phase: bool = False, time_scale: float | None = None,
                horizon_s: float | None = None, max_speed_change: float = 0.15,
                deadband_s: float = 0.3, on_circle_tol: float = 0.25,
                offsets_override_s: dict[str, float] | None = None,
                status_period_s: float = 1.0, out=None, stop: threading.Event | None = None,
                discover_timeout_s: float = 5.0, timeouts: Timeouts = Timeouts()) -> StartReport:
    """Start each aircraft at its scheduled offset and monitor phase; return what was measured.

    duration_s: monitoring length in VEHICLE seconds after the last release (None = until
    Ctrl-C or `stop`). offsets_override_s: extra delay (vehicle s) per aircraft name, e.g. to
    test phase keeping on a late starter. Ctrl-C ends monitoring and leaves the aircraft
    loitering (their nominal airspeed restored if keep-phase changed it).
    """
    out = out if out is not None else sys.stdout
    pm = load_plan_missions(plan_dir)
    offsets_override_s = offsets_override_s or {}
    with GroundStation(connections, signing_key=signing_key) as gs:
        discovered = None
        if all(a.sysid is None for a in pm.aircraft) and not sysid_map:
            discovered = sorted(gs.discover(timeout_s=min(3.0, discover_timeout_s)))
        mapping = resolve_mapping(pm, sysid_map or {}, discovered)
        found = gs.require(mapping.values(), timeout_s=discover_timeout_s)
        ft = timing_from_plan(pm.plan, mapping)
        problems = [f"{a.name} (sysid {a.sysid}): autopilot {found[a.sysid][1].autopilot_name}, plan is "
                    f"for {a.autopilot}" for a in ft.aircraft
                    if found[a.sysid][1].autopilot != DIALECT_AUTOPILOT[a.autopilot]]
        if problems:
            raise PrecheckError("; ".join(problems) + " (nothing was sent)")
        clients = {a.name: MissionClient(found[a.sysid][0], a.sysid, found[a.sysid][1].compid, timeouts)
                   for a in ft.aircraft}
        clocks = {a.name: VehicleClock(found[a.sysid][0], a.sysid, time_scale) for a in ft.aircraft}
        tracks = {a.name: _Track(a, ft) for a in ft.aircraft}
        horizon = horizon_s if horizon_s is not None else ft.lap_s
        statuses = [AircraftStatus(a.name, a.sysid) for a in ft.aircraft]
        st = {s.name: s for s in statuses}
        report = StartReport(statuses, ft.lap_s, {a.name: a.entry_offset_s for a in ft.aircraft})
        ref = ft.aircraft[0].name

        # the mission clock: vehicle seconds of the reference vehicle since now
        deadline = time.monotonic() + discover_timeout_s
        while clocks[ref].now_s() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        v0 = clocks[ref].now_s()
        if v0 is None:
            raise LinkError(f"sysid {ft.aircraft[0].sysid}: no time_boot_ms (SYSTEM_TIME / GLOBAL_POSITION_INT) "
                            f"received; cannot keep the schedule in vehicle time")
        def mission_s() -> float:
            return clocks[ref].now_s() - v0

        release_at = {a.name: a.release_s - ft.t0_plan_s + offsets_override_s.get(a.name, 0.0)
                      for a in ft.aircraft}
        last_release = max(release_at.values())
        pending = sorted(ft.aircraft, key=lambda a: release_at[a.name])
        starters: list[threading.Thread] = []
        tty = hasattr(out, "isatty") and out.isatty()
        last_print = -1e9
        speed_sent: dict[str, tuple[float, float]] = {}
        stop = stop or threading.Event()

        def do_start(a: AircraftTiming):
            s = st[a.name]
            try:
                _start_one(clients[a.name], found[a.sysid][1], a)
                s.release_mission_s = mission_s()
            except ConvoyMavError as exc:
                s.error = str(exc)

        try:
            while not stop.is_set():
                now_m = mission_s()
                while pending and now_m >= release_at[pending[0].name]:
                    a = pending.pop(0)
                    st[a.name].released = True
                    th = threading.Thread(target=do_start, args=(a,), daemon=True, name=f"start {a.name}")
                    th.start()
                    starters.append(th)
                t_plan = now_m + ft.t0_plan_s
                for a in ft.aircraft:
                    s = st[a.name]
                    if not s.released or s.error:
                        continue
                    link = found[a.sysid][0]
                    pos = link.latest(a.sysid, "GLOBAL_POSITION_INT", max_age_s=2.0)
                    if pos is None:
                        continue
                    lat, lon = pos.lat / 1e7, pos.lon / 1e7
                    e, n, _ = geodetic2enu(lat, lon, 0.0, a.center_lat_deg, a.center_lon_deg, 0.0)
                    rad = math.hypot(e, n)
                    s.radial_error_m = rad - a.radius_m
                    if ft.convoy_lat_deg is not None and ft.convoy_radius_m:
                        inside = distance_m(lat, lon, ft.convoy_lat_deg, ft.convoy_lon_deg) <= ft.convoy_radius_m
                        if inside and not s._inside and abs(s.radial_error_m) <= on_circle_tol * a.radius_m:
                            s.entries_plan_s.append(t_plan)
                        s._inside = inside
                    if abs(s.radial_error_m) > on_circle_tol * a.radius_m:
                        s.ahead_s = None       # still en route to its circle
                        continue
                    s.ahead_s = tracks[a.name].ahead_s(math.atan2(n, e) % TWO_PI, t_plan)
                    if keep_phase and s.release_mission_s is not None:
                        dt = s.ahead_s if abs(s.ahead_s) > deadband_s else 0.0
                        v = a.airspeed_mps * (1.0 - dt / horizon)
                        lo = max(a.airspeed_min_mps, a.airspeed_mps * (1 - max_speed_change))
                        hi = min(a.airspeed_max_mps, a.airspeed_mps * (1 + max_speed_change))
                        v = round(min(hi, max(lo, v)), 1)
                        prev = speed_sent.get(a.name)
                        if prev is None or abs(prev[0] - v) >= 0.2 or (now_m - prev[1] > 10 and prev[0] != v):
                            try:
                                change_speed(clients[a.name], v)
                                speed_sent[a.name] = (v, now_m)
                                s.speed_cmd_mps = v
                            except ConvoyMavError as exc:
                                s.error = str(exc)
                report.samples.append({"t_plan_s": t_plan,
                                       **{s.name: s.ahead_s for s in statuses}})
                if time.monotonic() - last_print >= status_period_s:
                    last_print = time.monotonic()
                    spacing = []
                    order = sorted(ft.aircraft, key=lambda a: a.entry_offset_s)
                    for a, b in zip(order, order[1:]):
                        sa, sb = st[a.name].ahead_s, st[b.name].ahead_s
                        if sa is not None and sb is not None:
                            spacing.append(f"{a.name}->{b.name} {b.entry_offset_s - a.entry_offset_s + sa - sb:.1f}s")
                    line = format_status(t_plan, statuses, spacing)
                    print(("\r" + line + "\033[K") if tty else line, file=out, end="" if tty else "\n",
                          flush=True)
                if duration_s is not None and not pending and now_m >= last_release + duration_s:
                    break
                time.sleep(0.05)
        except KeyboardInterrupt:
            print("\nmonitoring stopped; aircraft left loitering on their circles", file=out)
        finally:
            for th in starters:
                th.join(timeout=5.0)
            if keep_phase:      # leave them at their planned airspeed, not a correction
                for a in ft.aircraft:
                    if a.name in speed_sent and speed_sent[a.name][0] != a.airspeed_mps:
                        try:
                            change_speed(clients[a.name], a.airspeed_mps)
                        except ConvoyMavError:
                            pass
            if tty:
                print(file=out)
        return report
