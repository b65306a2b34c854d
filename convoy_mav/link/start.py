"""Coordinated start and phase keeping (paper section IV: the i-th UAV enters the convoy circle
at i*lap/N, kept "by slowing down and speeding up with respect to the other UAVs").

Time: everything runs in VEHICLE time, read from the vehicles' own `time_boot_ms` (SYSTEM_TIME,
GLOBAL_POSITION_INT, ...), so a fake fleet sped up X times and real aircraft are driven by the
same code; `time_scale` overrides the estimate (vehicle seconds per wall second).

Times: T0 is the common mission start (plan.json `schedule[].start_s` counts from it, and so do
`release_s` and `first_entry_s`); T0 is taken on each vehicle's own clock. Circle time 0 is
T0 + `missions.t_entry_s`, where each aircraft is at `phase_rad` (angle about its circle's
centre, ENU, CCW from east); the planned angle then advances at the circle's (wind-aware) rate.

Start actions, at T0 + start_s per aircraft:
- ArduPlane: MAV_CMD_DO_SET_MODE AUTO (custom mode 10) before T0 for all (it waits on the
  ground), then MAV_CMD_COMPONENT_ARM_DISARM at its start time: armed in AUTO it runs the
  mission from item 1 (takeoff). One already armed and flying is switched to AUTO then.
- PX4: arm if disarmed, then MAV_CMD_MISSION_START (300), which switches to AUTO.MISSION.
- Plans with release timing (form b) hold in a staging LOITER_UNLIM: at T0 + release_s the
  ground sets the join item current (MISSION_SET_CURRENT release_seq).

Phase error is a time: ahead_s = seconds the aircraft is ahead of its planned point on its
circle, from each GLOBAL_POSITION_INT and that sample's own time_boot_ms. --keep-phase commands
v = v_plan * (1 - (ahead_s - ref_s) / horizon_s) within the aircraft's airspeed limits with
MAV_CMD_DO_CHANGE_SPEED (178, speed type 0 = airspeed), ref_s being the fleet's median error
(the paper keeps spacing "with respect to the other UAVs") or 0 for the plan's absolute clock.
See `FleetReference` for which aircraft count in the fleet's reference and when, and
`_SpeedCommander` for how speed changes are limited and kept in order on a lossy link.

Retransmission: command timeouts are wall seconds, the schedule is vehicle seconds. On a fleet
running X times faster than wall time a 1 s retry after a lost COMMAND_LONG is X vehicle seconds
(a lost arming at 25x started an aircraft 26 s, most of a lap, late); so once the vehicle clock
rate is measured the command timeout is divided by it (`scaled_timeouts`); at 1x nothing changes.
"""

from __future__ import annotations

import math
import statistics
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from convoy_mav.errors import ConvoyMavError, LinkError
from convoy_mav.geo import distance_m, geodetic2enu
from convoy_mav.link.connection import (DIALECT_AUTOPILOT, GroundStation, Link, VehicleInfo)
from convoy_mav.link.errors import CommandError, PrecheckError
from convoy_mav.link.protocol import MissionClient, Timeouts
from convoy_mav.link.upload import load_plan_missions, resolve_mapping

TWO_PI = 2.0 * math.pi
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_MISSION_START = 300
MAV_CMD_DO_CHANGE_SPEED = 178
ARDUPLANE_MANUAL = 0
ARDUPLANE_AUTO = 10
START_MODES = ("scheduled", "common")
PX4_AUTO_MISSION = (4 << 16) | (4 << 24)     # main mode AUTO, sub mode MISSION
_TIME_MSGS = ("SYSTEM_TIME", "GLOBAL_POSITION_INT", "ATTITUDE", "LOCAL_POSITION_NED")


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


def _timeline_anchor(ac: dict) -> dict:
    """First entry (time, angle), flown lap and circle item from the aircraft's mission timeline."""
    timeline = ac.get("timeline") or {}
    circle = [it["seq"] for it in timeline.get("items") or [] if it.get("role") == "circle"]
    out = {"circle_seq": int(circle[0])} if circle else {}
    entries = timeline.get("entry_times_s") or []
    if len(entries) < 2 or ac.get("entry_lat_deg") is None:
        return out
    e, n, _ = geodetic2enu(float(ac["entry_lat_deg"]), float(ac["entry_lon_deg"]), 0.0,
                           float(ac["center_lat_deg"]), float(ac["center_lon_deg"]), 0.0)
    return out | {"anchor_t_s": float(entries[0]), "anchor_rad": math.atan2(n, e) % TWO_PI,
                  "lap_flown_s": float(entries[1]) - float(entries[0])}


def timing_from_plan(plan: dict, mapping: dict[str, int]) -> FleetTiming:
    """Circles and the release schedule from plan.json (as export.plan_document writes it)."""
    missions = plan.get("missions") or {}
    timing = missions.get("timing", "mission")
    sched = {r["name"]: r for r in plan.get("schedule") or [] if "name" in r}
    sc_ac = ((plan.get("scenario") or {}).get("aircraft") or {})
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
            **_timeline_anchor(ac)))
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


class _Track:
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

    @property
    def settled(self) -> bool:
        """The rate is known: given, or measured over more than a second."""
        if self.fixed_scale is not None:
            return True
        s = self._sample()
        return self._first is not None and s is not None and s[0] - self._first[0] > 1.0


@dataclass
class AircraftStatus:
    name: str
    sysid: int
    started: bool = False
    released: bool = False
    t0_vehicle_s: float | None = None     # this vehicle's clock at T0 (its start)
    ahead_s: float | None = None          # + ahead of its planned point on the circle, - behind
    radial_error_m: float | None = None
    speed_cmd_mps: float | None = None
    entries_s: list[float] = field(default_factory=list)   # convoy-disk entries, s after T0
    speed_failures: int = 0               # DO_CHANGE_SPEED never acknowledged (sent again later)
    error: str = ""
    _last: tuple[float, float] | None = None                # (t_s, distance to convoy - r)


@dataclass
class StartReport:
    statuses: list[AircraftStatus]
    lap_s: float
    planned_first_entry_s: dict[str, float | None]
    samples: list[tuple[float, str, float]] = field(default_factory=list)   # (t_s, name, ahead_s)
    speed_commands: list[tuple[float, str, float]] = field(default_factory=list)  # (t_s, name, mps)
    interrupted: bool = False
    start_mode: str = "scheduled"          # "scheduled" (each at its offset) | "common" (all at once)
    keep_phase: bool = False

    def status(self, name: str) -> AircraftStatus:
        return next(s for s in self.statuses if s.name == name)

    def entry_spacing(self) -> list[tuple[str, str, float, float]]:
        """(a, b, planned_s, measured_s) between consecutive first entries into the convoy disk."""
        order = sorted((s for s in self.statuses if self.planned_first_entry_s.get(s.name) is not None),
                       key=lambda s: self.planned_first_entry_s[s.name])
        out = []
        for a, b in zip(order, order[1:]):
            if a.entries_s and b.entries_s:
                out.append((a.name, b.name,
                            self.planned_first_entry_s[b.name] - self.planned_first_entry_s[a.name],
                            b.entries_s[0] - a.entries_s[0]))
        return out


def _arm(client: MissionClient, arm_timeout_s: float) -> None:
    """Arm, asking again while the vehicle refuses (ArduPlane refuses for its first 25-35 s,
    until the EKF uses GPS); the last refusal is raised after arm_timeout_s."""
    deadline = time.monotonic() + arm_timeout_s
    while True:
        try:
            client.command(MAV_CMD_COMPONENT_ARM_DISARM, (1,), "MAV_CMD_COMPONENT_ARM_DISARM arm")
            return
        except CommandError as exc:
            if exc.result not in (1, 4) or time.monotonic() >= deadline:   # TEMPORARILY_REJECTED, FAILED
                raise
            time.sleep(1.0)


def _prepare_one(client: MissionClient, info: VehicleInfo, a: AircraftTiming) -> None:
    """Before T0: a disarmed ArduPlane is put in AUTO already (it waits on the ground), so that at
    its start time one command, the arming, starts it: one round trip less of timing error."""
    if a.autopilot == "ardupilot" and not info.armed:
        client.command(MAV_CMD_DO_SET_MODE, (1, ARDUPLANE_AUTO), "MAV_CMD_DO_SET_MODE AUTO")


def _start_one(client: MissionClient, info: VehicleInfo, a: AircraftTiming, arm_timeout_s: float) -> None:
    """Start one aircraft's mission, as each autopilot expects."""
    if a.autopilot == "ardupilot":
        # ArduPlane: in AUTO (set by _prepare_one), arming runs the mission from item 1 (takeoff);
        # an aircraft already armed and flying starts it by switching to AUTO
        if info.armed:
            client.command(MAV_CMD_DO_SET_MODE, (1, ARDUPLANE_AUTO), "MAV_CMD_DO_SET_MODE AUTO")
        else:
            _arm(client, arm_timeout_s)
    else:
        # PX4: arm, then MAV_CMD_MISSION_START (switches to AUTO.MISSION from the first item);
        # not armed early, since PX4 disarms again if it does not take off within seconds
        if not info.armed:
            _arm(client, arm_timeout_s)
        client.command(MAV_CMD_MISSION_START, (0, 0), "MAV_CMD_MISSION_START")


def _arm_in_place(client: MissionClient, info: VehicleInfo, a: AircraftTiming, arm_timeout_s: float) -> None:
    """Common start, before T0: arm normally without starting the mission. A disarmed ArduPlane
    left in AUTO would take off the moment it is armed, so it is put in MANUAL first (on the
    ground, throttle at idle, it just sits)."""
    if info.armed:
        return
    if a.autopilot == "ardupilot" and info.custom_mode == ARDUPLANE_AUTO:
        client.command(MAV_CMD_DO_SET_MODE, (1, ARDUPLANE_MANUAL), "MAV_CMD_DO_SET_MODE MANUAL")
    _arm(client, arm_timeout_s)


def _switch_to_mission(client: MissionClient, a: AircraftTiming) -> None:
    """Common start, at T0: every armed aircraft into its mission, as an operator flicking each to
    AUTO would (ArduPlane: mode AUTO runs the mission from item 1; PX4: MISSION_START)."""
    if a.autopilot == "ardupilot":
        client.command(MAV_CMD_DO_SET_MODE, (1, ARDUPLANE_AUTO), "MAV_CMD_DO_SET_MODE AUTO")
    else:
        client.command(MAV_CMD_MISSION_START, (0, 0), "MAV_CMD_MISSION_START")


def _all_at_once(names, fn: Callable[[str], None]) -> dict[str, str]:
    """Run fn(name) for every name in parallel threads released together; name -> error text."""
    errors: dict[str, str] = {}
    go = threading.Event()

    def one(name: str) -> None:
        go.wait()
        try:
            fn(name)
        except ConvoyMavError as exc:
            errors[name] = str(exc)

    threads = [threading.Thread(target=one, args=(n,), daemon=True, name=f"common {n}") for n in names]
    for th in threads:
        th.start()
    go.set()
    for th in threads:
        th.join()
    return errors


def change_speed(client: MissionClient, airspeed_mps: float, retries: int = 2) -> None:
    client.command(MAV_CMD_DO_CHANGE_SPEED, (0, airspeed_mps, -1), "MAV_CMD_DO_CHANGE_SPEED", retries=retries)


def format_status(t_s: float, statuses: list[AircraftStatus], spacing: list[str]) -> str:
    parts = [f"T0+{t_s:7.1f}s"]
    for s in statuses:
        if s.error:
            parts.append(f"{s.name}: FAILED")
        elif not s.started:
            parts.append(f"{s.name}: waiting")
        elif s.ahead_s is None:
            parts.append(f"{s.name}: en route")
        else:
            v = f" v={s.speed_cmd_mps:.1f}" if s.speed_cmd_mps is not None else ""
            parts.append(f"{s.name}: {s.ahead_s:+6.1f}s{v}")
    if spacing:
        parts.append("spacing " + " ".join(spacing))
    return " | ".join(parts)


def scaled_timeouts(t: Timeouts, rate: float, floor_s: float = 0.05) -> Timeouts:
    """Command timeout in wall seconds worth the same VEHICLE time at `rate` (vehicle s per wall
    s); never below `floor_s` (a loopback round trip to a fake vehicle stays well under it)."""
    if rate <= 1.0:
        return t
    return replace(t, command_timeout_s=max(floor_s, t.command_timeout_s / rate))


@dataclass
class _Sample:
    t_s: float          # the sample's own vehicle time, s after T0
    ahead_s: float
    joined_s: float     # first sample of the current uninterrupted stretch on the circle


class FleetReference:
    """The fleet's timing reference for phase keeping (paper section IV: spacing is kept "with
    respect to the other UAVs", so what matters is each aircraft's error against the others).

    Only aircraft that are *settled* count: on their circle for at least `settle_s` without a
    break. Right after a join the aircraft is still turning onto the circle (ahead_s from its
    angle is meaningless then), and an aircraft that joined a lap late wraps to an error of
    either sign; letting it into the median would steer early joiners against it.
    Only *fresh* samples count: an aircraft whose GLOBAL_POSITION_INT has not come through for
    more than `stale_s` (lossy link, or its stream rate request was lost) would pull the median
    towards where it was, not where it is.
    The reference exists only with at least `min_aircraft` settled fresh aircraft (2: one alone
    has no "other UAVs"); until then no aircraft is corrected (it flies the planned airspeed), so
    the first aircraft to join is not driven by the plan's absolute clock and then against a
    reference that jumps as the others arrive."""

    def __init__(self, settle_s: float, stale_s: float, min_aircraft: int = 2):
        self.settle_s, self.stale_s, self.min_aircraft = settle_s, stale_s, min_aircraft
        self._last: dict[str, _Sample] = {}

    def update(self, name: str, t_s: float, ahead_s: float | None) -> None:
        """A new sample (ahead_s None: not on its circle, which ends the settled stretch)."""
        if ahead_s is None:
            self._last.pop(name, None)
            return
        prev = self._last.get(name)
        joined = prev.joined_s if prev is not None and t_s - prev.t_s <= self.stale_s else t_s
        self._last[name] = _Sample(t_s, ahead_s, joined)

    def settled(self, name: str, now_s: float) -> bool:
        s = self._last.get(name)
        return s is not None and now_s - s.t_s <= self.stale_s and s.t_s - s.joined_s >= self.settle_s

    def reference_s(self, now_s: dict[str, float]) -> float | None:
        """Median ahead_s of the settled fresh aircraft (`now_s`: each one's vehicle time after
        T0), or None while fewer than min_aircraft qualify."""
        on = [s.ahead_s for n, s in self._last.items() if n in now_s and self.settled(n, now_s[n])]
        return statistics.median(on) if len(on) >= self.min_aircraft else None


class _SpeedCommander:
    """One aircraft's DO_CHANGE_SPEED commands: at most one in flight (a retried older command
    must not land after a newer one), at most one per `min_interval_s` of vehicle time, and each
    step at most `max_step_mps` from the last one sent (rate limit: phase keeping nudges the
    airspeed; a single noisy sample must not slam it from limit to limit). A command that is
    never acknowledged on a lossy link is not fatal: the next sample sends the speed again."""

    def __init__(self, a: AircraftTiming, min_interval_s: float, max_step_mps: float):
        self.a, self.min_interval_s, self.max_step_mps = a, min_interval_s, max_step_mps
        self.sent_mps: float = a.airspeed_mps        # what the aircraft flies (believed)
        self.changed = False                          # any command accepted
        self.last_t_s = -1e9
        self.busy = False
        self.failures = 0
        self.lock = threading.Lock()

    def next_mps(self, want_mps: float, t_s: float) -> float | None:
        """The speed to send now towards `want_mps`, or None (nothing to send now)."""
        with self.lock:
            if self.busy or t_s - self.last_t_s < self.min_interval_s or abs(want_mps - self.sent_mps) < 0.2:
                return None
            step = max(-self.max_step_mps, min(self.max_step_mps, want_mps - self.sent_mps))
            self.busy, self.last_t_s = True, t_s
            return round(self.sent_mps + step, 1)

    def done(self, v_mps: float, ok: bool) -> None:
        with self.lock:
            self.busy = False
            if ok:
                self.sent_mps, self.changed = v_mps, True
            else:
                self.failures += 1
                self.last_t_s = -1e9      # try again at the next sample


def phase_speed_mps(a: AircraftTiming, ahead_s: float, horizon_s: float, deadband_s: float) -> float:
    """Airspeed that removes `ahead_s` of timing error over about `horizon_s`, within limits
    (paper section IV: keep the entry spacing by slowing down and speeding up)."""
    dt = ahead_s if abs(ahead_s) > deadband_s else 0.0
    v = a.airspeed_mps * (1.0 - dt / horizon_s)
    return round(min(a.airspeed_max_mps, max(a.airspeed_min_mps, v)), 1)


def start_fleet(plan_dir: str | Path, connections: list[str], *, sysid_map: dict[str, int] | None = None,
                signing_key: bytes | None = None, duration_s: float | None = None,
                keep_phase: bool = False, time_scale: float | None = None,
                horizon_s: float | None = None, deadband_s: float = 0.3, on_circle_tol: float = 0.25,
                phase_reference: str = "fleet", arm_timeout_s: float = 10.0,
                settle_s: float | None = None, stale_s: float | None = None,
                speed_step_mps: float = 1.0, speed_interval_s: float = 1.0,
                delays_s: dict[str, float] | None = None, status_period_s: float = 1.0,
                position_rate_hz: float = 20.0, out=None, stop: threading.Event | None = None,
                discover_timeout_s: float = 5.0, timeouts: Timeouts = Timeouts(),
                on_message: Callable | None = None, start_mode: str = "scheduled") -> StartReport:
    """Start each aircraft at its scheduled offset and monitor its phase; return what was measured.

    start_mode: "scheduled" (default) starts each aircraft at its offset from plan.json, as above;
    "common" arms every aircraft normally, then switches all to their missions at one instant
    (T0) and steers nothing afterwards: how an operator without this tool would fly the missions,
    so the missions' own timing is judged alone (keep_phase must be off; needs mission timing).

    duration_s: monitoring length in VEHICLE seconds after T0 (None: until Ctrl-C or `stop`).
    delays_s: extra start delay (vehicle s) per aircraft name (e.g. to rehearse a late starter).
    phase_reference: "fleet" (default) keeps each aircraft's timing error relative to the fleet's
    median, i.e. the entry spacing; "plan" holds each to the plan's absolute clock.
    settle_s / stale_s: an aircraft counts in the fleet reference, and is corrected, once it has
    been on its circle this long (vehicle s; default a quarter lap), with a position sample no
    older than stale_s (default an eighth of a lap); see FleetReference.
    speed_step_mps / speed_interval_s: rate limit of speed commands (see _SpeedCommander).
    on_message(msg): called with every message received (e.g. a telemetry recorder).
    Ctrl-C ends monitoring and leaves the aircraft flying their missions (loitering on their
    circles); if keep-phase changed an airspeed, the planned airspeed is restored.
    """
    out = out if out is not None else sys.stdout
    if phase_reference not in ("fleet", "plan"):
        raise LinkError(f"phase_reference {phase_reference!r}: expected 'fleet' or 'plan'")
    if start_mode not in START_MODES:
        raise LinkError(f"--start {start_mode!r}: expected one of {', '.join(START_MODES)}")
    if start_mode == "common" and keep_phase:
        raise LinkError("--start common steers nothing after T0; it cannot be combined with --keep-phase")
    pm = load_plan_missions(plan_dir)
    if start_mode == "common" and (pm.plan.get("missions") or {}).get("timing", "mission") != "mission":
        raise LinkError("--start common flies the missions' own timing; this plan releases its aircraft "
                        "from the ground (plan --timing release): use the scheduled start")
    delays_s = delays_s or {}
    unknown = sorted(set(delays_s) - {a.name for a in pm.aircraft})
    if unknown:
        raise LinkError(f"--delay {unknown[0]}: not an aircraft of the plan")
    if start_mode == "common" and any(delays_s.values()):
        raise LinkError("--start common starts every aircraft at one instant; a late start needs the "
                        "scheduled start")
    report: StartReport | None = None
    with GroundStation(connections, signing_key=signing_key, on_message=on_message) as gs:
        discovered = None
        if all(a.sysid is None for a in pm.aircraft) and not sysid_map:
            discovered = sorted(gs.discover(timeout_s=min(3.0, discover_timeout_s)))
        mapping = resolve_mapping(pm, sysid_map or {}, discovered)
        found = gs.require(mapping.values(), timeout_s=discover_timeout_s)
        ft = timing_from_plan(pm.plan, mapping)
        problems = [f"{a.name} (sysid {a.sysid}): HEARTBEAT autopilot is {found[a.sysid][1].autopilot_name}, "
                    f"the plan is for {a.autopilot}" for a in ft.aircraft
                    if found[a.sysid][1].autopilot != DIALECT_AUTOPILOT[a.autopilot]]
        if problems:
            raise PrecheckError("; ".join(problems) + " (nothing was sent)")
        clients = {a.name: MissionClient(found[a.sysid][0], a.sysid, found[a.sysid][1].compid, timeouts)
                   for a in ft.aircraft}
        links = {a.name: found[a.sysid][0] for a in ft.aircraft}
        clocks = {a.name: VehicleClock(links[a.name], a.sysid, time_scale) for a in ft.aircraft}
        tracks = {a.name: _Track(a, ft) for a in ft.aircraft}
        horizon = horizon_s if horizon_s is not None else ft.lap_s
        statuses = [AircraftStatus(a.name, a.sysid) for a in ft.aircraft]
        st = {s.name: s for s in statuses}
        report = StartReport(statuses, ft.lap_s, {a.name: a.first_entry_s for a in ft.aircraft},
                             start_mode=start_mode, keep_phase=keep_phase)
        stop = stop or threading.Event()

        # position often enough to time entries in vehicle time (real GCSs set stream rates too)
        for a in ft.aircraft:
            links[a.name].send(lambda mav, a=a: mav.command_long_send(
                a.sysid, found[a.sysid][1].compid, 511, 0, 33, 1e6 / position_rate_hz, 0, 0, 0, 0, 0))
        # wait until every vehicle clock's rate is measured (sped-up fakes run X times wall time)
        deadline = time.monotonic() + discover_timeout_s + 2.0
        while (any(c.now_s() is None for c in clocks.values())
               or any(not c.settled for c in clocks.values())) and time.monotonic() < deadline:
            time.sleep(0.05)
        for a in ft.aircraft:
            if clocks[a.name].now_s() is None:
                raise LinkError(f"sysid {a.sysid}: no time_boot_ms (SYSTEM_TIME / GLOBAL_POSITION_INT) "
                                f"received; cannot keep the schedule in vehicle time")
        # retries worth the same vehicle time on a sped-up fleet (see the module docstring)
        clients = {a.name: MissionClient(found[a.sysid][0], a.sysid, found[a.sysid][1].compid,
                                         scaled_timeouts(timeouts, clocks[a.name].rate))
                   for a in ft.aircraft}
        # the position stream request again, acknowledged this time: sent once on a lossy link it
        # may be lost, leaving that aircraft with a few stale samples a lap (not fatal: the
        # vehicle's default rate still times it, only coarser)
        for a in ft.aircraft:
            try:
                clients[a.name].command(511, (33, 1e6 / position_rate_hz), "MAV_CMD_SET_MESSAGE_INTERVAL")
            except ConvoyMavError:
                pass
        by_name = {a.name: a for a in ft.aircraft}
        if start_mode == "common":
            errs = _all_at_once(by_name, lambda n: _arm_in_place(clients[n], found[by_name[n].sysid][1],
                                                                 by_name[n], arm_timeout_s))
            if errs:
                raise LinkError("; ".join(f"{n}: {e}" for n, e in errs.items()) + " (no aircraft was started; "
                                "any that armed are still on the ground)")
            t0 = {a.name: clocks[a.name].now_s() for a in ft.aircraft}
            errs = _all_at_once(by_name, lambda n: _switch_to_mission(clients[n], by_name[n]))
            for a in ft.aircraft:
                st[a.name].started = a.name not in errs
                st[a.name].error = errs.get(a.name, "")
        else:
            prep_errors = []
            for a in ft.aircraft:
                try:
                    _prepare_one(clients[a.name], found[a.sysid][1], a)
                except ConvoyMavError as exc:
                    prep_errors.append(str(exc))
            if prep_errors:
                raise LinkError("; ".join(prep_errors) + " (no aircraft was started)")
            # T0 on each vehicle's own clock; a delayed aircraft simply starts later on it
            t0 = {a.name: clocks[a.name].now_s() for a in ft.aircraft}
        for a in ft.aircraft:
            st[a.name].t0_vehicle_s = t0[a.name]

        def since_t0(name: str) -> float:
            return clocks[name].now_s() - t0[name]

        actions: list[threading.Thread] = []
        to_start = {} if start_mode == "common" else \
            {a.name: a.start_s + delays_s.get(a.name, 0.0) for a in ft.aircraft}
        to_release = {a.name: a.release_s + delays_s.get(a.name, 0.0) for a in ft.aircraft
                      if a.release_s is not None and a.release_seq is not None}
        fleet_ref = FleetReference(settle_s if settle_s is not None else ft.lap_s / 4.0,
                                   stale_s if stale_s is not None else ft.lap_s / 8.0)
        speeds = {a.name: _SpeedCommander(a, speed_interval_s, speed_step_mps) for a in ft.aircraft}
        last_pos_t: dict[str, int] = {}
        tty = hasattr(out, "isatty") and out.isatty()
        last_print = -1e9

        def act(name: str, what: Callable[[], None], flag: str | None):
            s = st[name]
            try:
                what()
                if flag:
                    setattr(s, flag, True)
            except ConvoyMavError as exc:
                s.error = str(exc)

        def speed_worker(name: str, v: float):
            try:
                change_speed(clients[name], v)
                speeds[name].done(v, True)
            except ConvoyMavError:
                speeds[name].done(v, False)     # lost on the link: the next sample asks again
                st[name].speed_failures += 1

        def spawn_speed(name: str, v: float):
            th = threading.Thread(target=speed_worker, args=(name, v), daemon=True, name=f"speed {name}")
            th.start()
            actions.append(th)

        def spawn(name, what, flag):
            th = threading.Thread(target=act, args=(name, what, flag), daemon=True, name=f"{flag or 'speed'} {name}")
            th.start()
            actions.append(th)

        reported: set[str] = set()
        try:
            while not stop.is_set():
                # a vehicle that refused: its reason once, on its own line (the vehicle's words
                # are in the error), and no more attempts for it
                for s in statuses:
                    if s.error and s.name not in reported:
                        reported.add(s.name)
                        print(("\r\033[K" if tty else "") + f"{s.name} (sysid {s.sysid}): {s.error}",
                              file=out, flush=True)
                        to_release.pop(s.name, None)
                if reported and len(reported) == len(statuses):
                    break                   # every aircraft refused: nothing left to monitor
                for name in list(to_start):
                    if since_t0(name) >= to_start[name]:
                        del to_start[name]
                        a = by_name[name]
                        spawn(name, lambda a=a: _start_one(clients[a.name], found[a.sysid][1], a,
                                                           arm_timeout_s), "started")
                for name in list(to_release):
                    if st[name].started and since_t0(name) >= to_release[name]:
                        del to_release[name]
                        spawn(name, lambda n=name: clients[n].set_current(by_name[n].release_seq), "released")
                fresh = []
                for a in ft.aircraft:
                    s = st[a.name]
                    if not s.started or s.error:
                        continue
                    pos = links[a.name].latest(a.sysid, "GLOBAL_POSITION_INT", max_age_s=2.0)
                    if pos is None or last_pos_t.get(a.name) == pos.time_boot_ms:
                        continue
                    last_pos_t[a.name] = pos.time_boot_ms
                    t_s = pos.time_boot_ms / 1000.0 - t0[a.name]      # the sample's own vehicle time
                    lat, lon = pos.lat / 1e7, pos.lon / 1e7
                    e, n, _ = geodetic2enu(lat, lon, 0.0, a.center_lat_deg, a.center_lon_deg, 0.0)
                    s.radial_error_m = math.hypot(e, n) - a.radius_m
                    # on its circle = flying the circle's loiter item AND near the circle: a
                    # transit leg may cross the circle, and must not be phase-kept or timed
                    cur = links[a.name].latest(a.sysid, "MISSION_CURRENT")
                    on_item = a.circle_seq is None or (cur is not None and cur.seq >= a.circle_seq)
                    on_circle = on_item and abs(s.radial_error_m) <= on_circle_tol * a.radius_m
                    if ft.convoy_lat_deg is not None and ft.convoy_radius_m:
                        gap = distance_m(lat, lon, ft.convoy_lat_deg, ft.convoy_lon_deg) - ft.convoy_radius_m
                        if on_circle and s._last is not None and s._last[1] > 0 >= gap and t_s > s._last[0]:
                            # crossing time interpolated between the two samples
                            f = s._last[1] / (s._last[1] - gap)
                            s.entries_s.append(s._last[0] + f * (t_s - s._last[0]))
                        s._last = (t_s, gap)
                    if not on_circle:
                        s.ahead_s = None       # still en route to its circle
                        fleet_ref.update(a.name, t_s, None)
                        continue
                    s.ahead_s = tracks[a.name].ahead_s(math.atan2(n, e) % TWO_PI, t_s)
                    fleet_ref.update(a.name, t_s, s.ahead_s)
                    report.samples.append((t_s, a.name, s.ahead_s))
                    fresh.append(a)
                if keep_phase and fresh:
                    now = {a.name: since_t0(a.name) for a in ft.aircraft
                           if st[a.name].started and not st[a.name].error}
                    # "with respect to the other UAVs" (section IV): the spacing is what matters, so
                    # the reference is the fleet's (settled, fresh) median timing error
                    ref = fleet_ref.reference_s(now) if phase_reference == "fleet" else 0.0
                    for a in fresh:
                        s, sc = st[a.name], speeds[a.name]
                        if ref is None or not fleet_ref.settled(a.name, now[a.name]):
                            want = a.airspeed_mps      # no reference yet, or still joining
                        else:
                            want = phase_speed_mps(a, s.ahead_s - ref, horizon, deadband_s)
                        v = sc.next_mps(want, now[a.name])
                        if v is None:
                            continue
                        s.speed_cmd_mps = v
                        report.speed_commands.append((now[a.name], a.name, v))
                        spawn_speed(a.name, v)
                if time.monotonic() - last_print >= status_period_s:
                    last_print = time.monotonic()
                    spacing = []
                    order = sorted((a for a in ft.aircraft if a.first_entry_s is not None),
                                   key=lambda a: a.first_entry_s)
                    for a, b in zip(order, order[1:]):
                        sa, sb = st[a.name].ahead_s, st[b.name].ahead_s
                        if sa is not None and sb is not None:
                            spacing.append(f"{a.name}>{b.name} {b.first_entry_s - a.first_entry_s + sa - sb:.1f}s")
                    line = format_status(since_t0(ft.aircraft[0].name), statuses, spacing)
                    print(("\r" + line + "\033[K") if tty else line, file=out, end="" if tty else "\n",
                          flush=True)
                if duration_s is not None and not to_start and not to_release \
                        and min(since_t0(a.name) for a in ft.aircraft) >= duration_s:
                    break
                # sleep to the next scheduled action if it is sooner (at 20x, 20 ms is 0.4 s)
                due = [(to_start[n] - since_t0(n)) / clocks[n].rate for n in to_start]
                due += [(to_release[n] - since_t0(n)) / clocks[n].rate for n in to_release if st[n].started]
                time.sleep(max(0.0, min([0.02, *due])))
        except KeyboardInterrupt:
            report.interrupted = True
        finally:
            for th in actions:
                th.join(timeout=5.0)
            if keep_phase:      # leave them at their planned airspeed, not a correction
                for a in ft.aircraft:
                    if speeds[a.name].changed and speeds[a.name].sent_mps != a.airspeed_mps \
                            or speeds[a.name].failures:
                        try:        # the last word: retried as long as a mission item would be
                            change_speed(clients[a.name], a.airspeed_mps, retries=timeouts.retries)
                        except ConvoyMavError:
                            pass
            if tty:
                print(file=out)
            if report.interrupted:
                print("monitoring stopped; the aircraft keep flying their missions (loitering on "
                      "their circles)", file=out)
    return report
