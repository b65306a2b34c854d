"""`land_fleet`: end the watch. Aircraft leave the circle one at a time, at the crew's interval,
each on its own way home (missions/landing.py: its own layer, then the one glide path into its
launch point), and are reported landed and disarmed.

What is told to whom, when (the pure part, `LandTarget` / `landing_targets` / `leave_due`):
- in plan order (or the `only` subset in that order), one aircraft every `interval_s` vehicle
  seconds (counted from the previous one's acknowledged command); each is sent home when it passes
  its leave point on its circle (the bearing of its way home's first waypoint, just outside the
  circle; within LEAVE_WINDOW_RAD before it), so it leaves outward from its own slot instead of
  cutting across the shared circle; after 1.5 laps without passing it (no fix, a stale stream) it
  is sent anyway;
- ArduPlane: MAV_CMD_DO_LAND_START (189). ArduPlane's GCS_MAVLINK_Plane::handle_command_int_packet
  calls AP_Mission::jump_to_landing_sequence (the nearest DO_LAND_START made current, resumed if the
  mission had stopped) and switches to AUTO: ACCEPTED, else FAILED "Unable to start landing
  sequence" (a mission without one);
- PX4: the first item of the way home (the one after the circle's loiter) made current:
  MISSION_SET_CURRENT in AUTO.MISSION (mavlink_mission.cpp handle_mission_set_current; success is
  a MISSION_CURRENT with that seq), else MAV_CMD_MISSION_START with it as first item (Navigator::run
  VEHICLE_CMD_MISSION_START: set_current_mission_index(param1)). PX4's own MAV_CMD_DO_LAND_START
  (Navigator::run) restarts the mission at its mission.land_start_index, or says "planned mission
  landing not available"; how that index is found without a DO_LAND_START item differs between
  PX4 versions (the landing pattern's start in newer ones), so it is not relied on.
- landed: HEARTBEAT disarmed (base_mode without MAV_MODE_FLAG_SAFETY_ARMED) and on the ground
  (EXTENDED_SYS_STATE landed_state ON_GROUND, or, without it, relative altitude under 2 m) after
  the aircraft was sent home. The touchdown is the first position under 0.5 m (or the first
  ON_GROUND); its distance from the aircraft's NAV_LAND point (its launch point) is reported,
  and where it stands after its roll-out.
- closest approach: between every two airborne aircraft (relative altitude above 2 m, not landed)
  from every GLOBAL_POSITION_INT received, each on its own clock since the landing began,
  interpolated onto one time grid (3-D and horizontal; `_closest`).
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
from convoy_mav.geo import earth_of, geodetic2enu
from convoy_mav.link.connection import GroundStation
from convoy_mav.link.protocol import MissionClient, Timeouts
from convoy_mav.link.start import PX4_AUTO_MISSION, VehicleClock, scaled_timeouts
from convoy_mav.link.upload import PlanMissions, load_plan_missions, resolve_mapping
from convoy_mav.missions.items import MissionItem

MAV_CMD_DO_LAND_START = 189
MAV_CMD_MISSION_START = 300
DO_LAND_START = 189
NAV_LAND = 21
LOITERS = (17, 18, 19, 31)
DEFAULT_INTERVAL_S = 60.0
LEAVE_WINDOW_RAD = math.radians(15.0)
GROUND_ALT_M = 2.0                 # below this (relative to home) an aircraft counts as on the ground
TOUCHDOWN_ALT_M = 0.5              # the first position this low after being sent home is the touchdown
ROLLOUT_S = 15.0                   # vehicle s after the last disarmed: where each stands after its roll-out
MAV_LANDED_STATE_ON_GROUND = 1


@dataclass(frozen=True)
class LandTarget:
    """One aircraft's way home, read from its mission."""

    name: str
    sysid: int
    autopilot: str
    seq: int                       # ArduPlane: its DO_LAND_START; PX4: the first item of the way home
    center_lat_deg: float          # its circle's loiter centre
    center_lon_deg: float
    radius_m: float
    direction: int                 # +1 CCW, -1 CW (seen from above)
    leave_rad: float               # angle about the centre (ENU, CCW from east) of its leave point
    land_lat_deg: float            # NAV_LAND: its launch point
    land_lon_deg: float
    layer_m: float                 # its way home's altitude, m above home
    route_m: float                 # length of the way home from the leave point, metres
    airspeed_mps: float

    @property
    def lap_s(self) -> float:
        return 2.0 * math.pi * self.radius_m / max(self.airspeed_mps, 1.0)

    def timeout_s(self) -> float:
        """How long (vehicle s) it may take from being sent home to standing disarmed: its route
        flown at half its airspeed, plus 1.5 laps of waiting for its leave point and 60 s."""
        return self.route_m / (0.5 * max(self.airspeed_mps, 1.0)) + 1.5 * self.lap_s + 60.0


def _latlon(it: MissionItem) -> tuple[float, float]:
    return it.x / 1e7, it.y / 1e7


def _circle_seq(items: tuple[MissionItem, ...], plan_ac: dict) -> int | None:
    roles = [r["seq"] for r in ((plan_ac.get("timeline") or {}).get("items") or []) if r.get("role") == "circle"]
    if roles and 0 <= int(roles[0]) < len(items):
        return int(roles[0])
    loiters = [k for k, it in enumerate(items) if it.command == 17]
    return loiters[-1] if loiters else None


def landing_targets(pm: PlanMissions, mapping: dict[str, int]) -> list[LandTarget]:
    """Every aircraft's way home in plan order; LinkError naming an aircraft whose mission has none
    (a plan written before missions could come home: plan and upload again)."""
    earth = earth_of(pm.plan)
    by_name = {a.get("name"): a for a in pm.plan.get("aircraft") or []}
    out = []
    for am in pm.aircraft:
        items = am.items
        pac = by_name.get(am.name, {})
        cseq = _circle_seq(items, pac)
        lands = [k for k, it in enumerate(items) if it.command == NAV_LAND]
        if cseq is None or not lands or lands[-1] <= cseq:
            raise LinkError(f"{am.name}: its mission has no landing after the circle; expected a plan "
                            "written by this convoy-mav (`convoy-mav plan`, then `upload`)")
        if am.autopilot == "ardupilot":
            starts = [k for k in range(cseq + 1, len(items)) if items[k].command == DO_LAND_START]
            if not starts:
                raise LinkError(f"{am.name}: its mission has no DO_LAND_START after the circle; plan and "
                                "upload again")
            seq = starts[0]
        else:
            seq = cseq + 1
        circle = items[cseq]
        clat, clon = _latlon(circle)
        route = [k for k in range(seq, lands[-1] + 1) if items[k].command < 95 and (items[k].x or items[k].y)]
        first = items[route[0]]
        e, n, _ = geodetic2enu(*_latlon(first), 0.0, clat, clon, 0.0, earth=earth)
        length = 0.0
        prev = None
        for k in route:
            p = _latlon(items[k])
            if prev is not None:
                a, b, _ = geodetic2enu(*p, 0.0, *prev, 0.0, earth=earth)
                length += math.hypot(a, b)
            prev = p
        r = abs(circle.param3) or float(pac.get("radius_m") or 100.0)
        direction = -1 if circle.param3 > 0 else 1          # p3 + clockwise
        llat, llon = _latlon(items[lands[-1]])
        out.append(LandTarget(am.name, mapping[am.name], am.autopilot, seq, clat, clon, r, direction,
                              math.atan2(n, e), llat, llon, max(float(items[k].z) for k in route), length + math.hypot(e, n),
                              float(pac.get("airspeed_mps") or 20.0)))
    return out


def leave_due(angle_rad: float, leave_rad: float, direction: int, window_rad: float = LEAVE_WINDOW_RAD) -> bool:
    """The aircraft (at `angle_rad` about its circle's centre, flying `direction`) is within
    `window_rad` before its leave point, or just past it (a quarter of the window)."""
    ahead = ((leave_rad - angle_rad) * direction) % (2.0 * math.pi)      # still to go, radians
    return ahead <= window_rad or ahead >= 2.0 * math.pi - 0.25 * window_rad


def crew_interval_s(plan: dict) -> float:
    """plan.json crew.interval_s (the crew's cadence), else DEFAULT_INTERVAL_S."""
    v = (plan.get("crew") or {}).get("interval_s")
    try:
        v = float(v)
    except (TypeError, ValueError):
        return DEFAULT_INTERVAL_S
    return v if v > 0 and math.isfinite(v) else DEFAULT_INTERVAL_S


@dataclass
class LandStatus:
    name: str
    sysid: int
    sent_s: float | None = None           # when it was sent home, vehicle s since the landing began
    command: str = ""
    touchdown_s: float | None = None
    disarmed_s: float | None = None
    touchdown_lat_deg: float | None = None
    touchdown_lon_deg: float | None = None
    touchdown_from_launch_m: float | None = None
    stop_from_launch_m: float | None = None   # where it stands after the roll-out
    error: str = ""

    @property
    def landed(self) -> bool:
        return self.disarmed_s is not None and self.touchdown_s is not None and not self.error

    def line(self) -> str:
        who = f"{self.name} (sysid {self.sysid})"
        if self.landed:
            return (f"{who}: landed and disarmed, touchdown {self.touchdown_s:.1f} s after the landing began, "
                    f"{self.touchdown_from_launch_m:.1f} m from its launch point (stopped "
                    f"{self.stop_from_launch_m:.1f} m from it)")
        if self.error:
            return f"{who}: NOT landed: {self.error}"
        return f"{who}: NOT landed"

    def to_json(self) -> dict:
        r = (lambda v, k=2: None if v is None else round(v, k))
        return {"name": self.name, "sysid": self.sysid, "landed": self.landed, "sent_s": r(self.sent_s),
                "command": self.command, "touchdown_s": r(self.touchdown_s), "disarmed_s": r(self.disarmed_s),
                "touchdown_lat_deg": r(self.touchdown_lat_deg, 7), "touchdown_lon_deg": r(self.touchdown_lon_deg, 7),
                "touchdown_from_launch_m": r(self.touchdown_from_launch_m),
                "stop_from_launch_m": r(self.stop_from_launch_m), "error": self.error}


@dataclass
class LandReport:
    statuses: list[LandStatus]
    interval_s: float
    closest_m: float | None = None            # 3-D, between airborne aircraft
    closest_horizontal_m: float | None = None
    closest_pair: tuple[str, str] | None = None
    closest_t_s: float | None = None
    duration_s: float = 0.0
    dry_run: bool = False
    plan_lines: list[str] = field(default_factory=list)

    @property
    def failed(self) -> list[LandStatus]:
        return [s for s in self.statuses if not s.landed]

    def to_json(self) -> dict:
        return {"interval_s": self.interval_s, "aircraft": [s.to_json() for s in self.statuses],
                "closest_approach_m": None if self.closest_m is None else round(self.closest_m, 2),
                "closest_horizontal_m": None if self.closest_horizontal_m is None else round(self.closest_horizontal_m, 2),
                "closest_pair": list(self.closest_pair) if self.closest_pair else None,
                "closest_t_s": None if self.closest_t_s is None else round(self.closest_t_s, 2),
                "duration_s": round(self.duration_s, 2), "all_landed": not self.failed}


def plan_lines(targets: list[LandTarget], interval_s: float) -> list[str]:
    """What would be sent to whom and when (--dry-run)."""
    out = []
    for k, t in enumerate(targets):
        how = ("MAV_CMD_DO_LAND_START (item %d)" % t.seq if t.autopilot == "ardupilot"
               else f"MISSION_SET_CURRENT {t.seq}")
        out.append(f"{t.name} (sysid {t.sysid}): from {k * interval_s:.0f} s, as it passes its leave point "
                   f"(bearing {(90.0 - math.degrees(t.leave_rad)) % 360.0:.0f} deg from its circle's centre): "
                   f"{how}; home at {t.layer_m:.0f} m, {t.route_m:.0f} m to its launch point")
    return out


def select(targets: list[LandTarget], only: list[str] | None) -> list[LandTarget]:
    if not only:
        return targets
    names = {t.name for t in targets}
    unknown = [n for n in only if n not in names]
    if unknown:
        raise LinkError(f"--only {unknown[0]}: not an aircraft of the plan (aircraft: {', '.join(sorted(names))})")
    return [t for t in targets if t.name in set(only)]


# -- the runner -----------------------------------------------------------------------------------

class _Touchdowns:
    """The link's message hook: per watched sysid the first GLOBAL_POSITION_INT under
    TOUCHDOWN_ALT_M (every message, not the runner's polling: at 25x a 20 ms poll is 11 m of
    roll-out); then the caller's own hook."""

    def __init__(self, then: Callable | None):
        self.then = then
        self.watch: set[int] = set()
        self.first: dict[int, tuple[float, float]] = {}
        self._prev: dict[int, tuple] = {}
        self.samples: dict[int, list[tuple[float, float, float, float]]] = {}   # (boot s, lat, lon, h)

    def __call__(self, msg) -> None:
        if msg.get_type() == "GLOBAL_POSITION_INT":
            sid = msg.get_srcSystem()
            lat, lon, h = msg.lat / 1e7, msg.lon / 1e7, msg.relative_alt / 1000.0
            t = msg.time_boot_ms / 1000.0
            if sid in self.watch and sid not in self.first and h < TOUCHDOWN_ALT_M:
                prev = self._prev.get(sid)
                if prev is not None and prev[5] > 0.1 and prev[2] > h:
                    # the last sample above the ground carried down its glide to 0 m: samples
                    # far apart (a slow stream, a loaded machine) would otherwise put the
                    # touchdown somewhere along the roll-out
                    dt = min(prev[2] / prev[5], max(t - prev[6], 0.0))
                    lat = prev[0] + prev[3] * dt / 111320.0
                    lon = prev[1] + prev[4] * dt / (111320.0 * max(math.cos(math.radians(prev[0])), 1e-6))
                self.first[sid] = (lat, lon)
            # (lat, lon, h, north m/s, east m/s, sink m/s, boot s)
            self._prev[sid] = (msg.lat / 1e7, msg.lon / 1e7, h, msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0, t)
            self.samples.setdefault(sid, []).append((t, msg.lat / 1e7, msg.lon / 1e7, h))
        if self.then is not None:
            self.then(msg)


class _Fleet:
    """Telemetry of the connected aircraft, read from the links' newest messages."""

    touchdowns: _Touchdowns | None = None

    def __init__(self, found: dict, targets: list[LandTarget], time_scale: float | None, earth: str):
        self.found, self.targets, self.earth = found, targets, earth
        self.clocks = {t.name: VehicleClock(found[t.sysid][0], t.sysid, time_scale) for t in targets}
        self.t0: dict[str, float] = {}

    def link(self, t: LandTarget):
        return self.found[t.sysid][0]

    def since(self, t: LandTarget) -> float:
        now = self.clocks[t.name].now_s()
        if now is None:
            return 0.0
        return now - self.t0.setdefault(t.name, now)

    def position(self, t: LandTarget):
        """(lat, lon, rel alt m) or None."""
        m = self.link(t).latest(t.sysid, "GLOBAL_POSITION_INT")
        if m is None:
            return None
        return m.lat / 1e7, m.lon / 1e7, m.relative_alt / 1000.0

    def armed(self, t: LandTarget) -> bool | None:
        info = self.link(t).vehicles().get(t.sysid)
        return None if info is None else info.armed

    def on_ground(self, t: LandTarget) -> bool | None:
        m = self.link(t).latest(t.sysid, "EXTENDED_SYS_STATE")
        if m is not None and m.landed_state:
            return m.landed_state == MAV_LANDED_STATE_ON_GROUND
        p = self.position(t)
        return None if p is None else p[2] < GROUND_ALT_M

    def angle(self, t: LandTarget) -> float | None:
        p = self.position(t)
        if p is None:
            return None
        e, n, _ = geodetic2enu(p[0], p[1], 0.0, t.center_lat_deg, t.center_lon_deg, 0.0, earth=self.earth)
        return math.atan2(n, e)

    def from_launch_m(self, t: LandTarget, lat: float, lon: float) -> float:
        e, n, _ = geodetic2enu(lat, lon, 0.0, t.land_lat_deg, t.land_lon_deg, 0.0, earth=self.earth)
        return math.hypot(e, n)


def send_home(client: MissionClient, link, t: LandTarget) -> str:
    """Send one aircraft home; the command's name. Raises ConvoyMavError if refused."""
    if t.autopilot == "ardupilot":
        client.command(MAV_CMD_DO_LAND_START, (), "MAV_CMD_DO_LAND_START")
        return "MAV_CMD_DO_LAND_START"
    info = link.vehicles().get(t.sysid)
    if info is not None and info.custom_mode == PX4_AUTO_MISSION:
        client.set_current(t.seq)
        return f"MISSION_SET_CURRENT {t.seq}"
    client.command(MAV_CMD_MISSION_START, (t.seq, t.seq), "MAV_CMD_MISSION_START")
    return f"MAV_CMD_MISSION_START {t.seq}"


def land_fleet(plan_dir: str | Path, connections: list[str], *, sysid_map: dict[str, int] | None = None,
               signing_key: bytes | None = None, interval_s: float | None = None,
               only: list[str] | None = None, dry_run: bool = False, timeout_s: float | None = None,
               time_scale: float | None = None, discover_timeout_s: float = 5.0,
               timeouts: Timeouts = Timeouts(), out=None, stop: threading.Event | None = None,
               on_message: Callable | None = None, status_period_s: float = 5.0,
               position_rate_hz: float = 10.0) -> LandReport:
    """Land the fleet (module docstring); the report has one LandStatus per aircraft.
    interval_s: vehicle seconds between two aircraft leaving (None: plan.json crew.interval_s, else
    60 s). timeout_s: per aircraft, vehicle seconds from being sent home to standing disarmed
    (None: from its route, LandTarget.timeout_s). dry_run: say what would be sent, send nothing."""
    out = out if out is not None else sys.stdout
    stop = stop or threading.Event()
    pm = load_plan_missions(plan_dir)
    if interval_s is None:
        interval_s = crew_interval_s(pm.plan)
    if not (interval_s >= 0 and math.isfinite(interval_s)):
        raise LinkError(f"--interval {interval_s:g}: expected >= 0 s")
    names = [a.name for a in pm.aircraft]
    if only:
        bad = [n for n in only if n not in names]
        if bad:
            raise LinkError(f"--only {bad[0]}: not an aircraft of the plan (aircraft: {', '.join(names)})")
    if dry_run and (sysid_map or all(a.sysid is not None for a in pm.aircraft)):
        mapping = resolve_mapping(pm, sysid_map or {}, None)
        targets = select(landing_targets(pm, mapping), only)
        rep = LandReport([LandStatus(t.name, t.sysid) for t in targets], interval_s, dry_run=True,
                         plan_lines=plan_lines(targets, interval_s))
        for line in rep.plan_lines:
            print(line, file=out)
        return rep
    if not connections:
        raise LinkError("--connect: missing; expected at least one connection string")
    touchdowns = _Touchdowns(on_message)
    with GroundStation(connections, signing_key=signing_key, on_message=touchdowns) as gs:
        discovered = None
        if all(a.sysid is None for a in pm.aircraft) and not sysid_map:
            discovered = sorted(gs.discover(timeout_s=min(3.0, discover_timeout_s)))
        mapping = resolve_mapping(pm, sysid_map or {}, discovered)
        targets = select(landing_targets(pm, mapping), only)
        if dry_run:
            rep = LandReport([LandStatus(t.name, t.sysid) for t in targets], interval_s, dry_run=True,
                             plan_lines=plan_lines(targets, interval_s))
            for line in rep.plan_lines:
                print(line, file=out)
            return rep
        found = gs.require([t.sysid for t in targets], timeout_s=discover_timeout_s)
        fleet = _Fleet(found, targets, time_scale, earth_of(pm.plan))
        fleet.touchdowns = touchdowns
        for t in targets:      # the position stream, for the leave point and the closest approach
            link = fleet.link(t)
            link.send(lambda mav, t=t: mav.command_long_send(t.sysid, found[t.sysid][1].compid, 511, 0, 33,
                                                             1e6 / position_rate_hz, 0, 0, 0, 0, 0))
        deadline = time.monotonic() + discover_timeout_s + 2.0
        while any(not c.settled or c.now_s() is None for c in fleet.clocks.values()) and time.monotonic() < deadline:
            time.sleep(0.05)
        clients = {t.name: MissionClient(found[t.sysid][0], t.sysid, found[t.sysid][1].compid,
                                         scaled_timeouts(timeouts, fleet.clocks[t.name].rate)) for t in targets}
        return _run(fleet, targets, clients, interval_s, timeout_s, out, stop, status_period_s)


def _run(fleet: _Fleet, targets: list[LandTarget], clients: dict, interval_s: float,
         timeout_s: float | None, out, stop: threading.Event, status_period_s: float) -> LandReport:
    statuses = {t.name: LandStatus(t.name, t.sysid) for t in targets}
    rep = LandReport(list(statuses.values()), interval_s)
    for t in targets:
        fleet.since(t)                         # each aircraft's clock starts here
    queue = list(targets)
    slot = [0.0]                               # the next may leave at this time (vehicle s)
    busy = threading.Event()                   # a landing command is in flight
    waiting_since: dict[str, float] = {}
    sending: dict[str, threading.Thread] = {}
    deadline: dict[str, float] = {}
    last_print = time.monotonic()
    done_at = None

    def say(text: str) -> None:
        print(text, file=out, flush=True)

    def send(t: LandTarget, st: LandStatus) -> None:
        # the next one's slot counts from when this one was told (acknowledged), not from when
        # it was asked: a slow answer would otherwise shorten the interval in vehicle time
        try:
            st.command = send_home(clients[t.name], fleet.link(t), t)
            st.sent_s = fleet.since(t)
            slot[0] = max(fleet.since(x) for x in targets) + interval_s
            say(f"{t.name} (sysid {t.sysid}): sent home at {st.sent_s:.1f} s ({st.command})")
        except ConvoyMavError as exc:
            st.error = f"refused the landing: {exc}"
            slot[0] = max(fleet.since(x) for x in targets)    # nobody left: the next one now
            say(f"{t.name} (sysid {t.sysid}): {st.error}")
        finally:
            busy.clear()

    while not stop.is_set():
        now = {t.name: fleet.since(t) for t in targets}
        ref = max(now.values()) if now else 0.0
        # the next one home: at its slot, as it passes its leave point (or after 1.5 laps)
        if queue and not busy.is_set() and ref >= slot[0]:
            t = queue[0]
            st = statuses[t.name]
            w = waiting_since.setdefault(t.name, now[t.name])
            ang = fleet.angle(t)
            if fleet.on_ground(t) or fleet.armed(t) is False:
                queue.pop(0)               # nothing to land: said, and the next one's turn now
                st.error = "not flying (on the ground or disarmed); not sent home"
                say(f"{t.name} (sysid {t.sysid}): {st.error}")
            elif (ang is not None and leave_due(ang, t.leave_rad, t.direction)) or now[t.name] - w >= 1.5 * t.lap_s:
                queue.pop(0)
                st.sent_s = now[t.name]
                if fleet.touchdowns is not None:
                    fleet.touchdowns.watch.add(t.sysid)
                deadline[t.name] = now[t.name] + (timeout_s if timeout_s is not None else t.timeout_s())
                busy.set()
                th = threading.Thread(target=send, args=(t, st), daemon=True, name=f"land {t.name}")
                th.start()
                sending[t.name] = th
        # who is down, who is late
        for t in targets:
            st = statuses[t.name]
            p = fleet.position(t)
            if st.sent_s is not None and not st.error and st.disarmed_s is None:
                ground = fleet.on_ground(t)
                # the touchdown: the first position on the ground (EXTENDED_SYS_STATE comes
                # slower than the position stream, and the aircraft rolls on meanwhile)
                down = p is not None and p[2] < TOUCHDOWN_ALT_M
                if (down or ground) and st.touchdown_s is None and p is not None:
                    st.touchdown_s = now[t.name]
                    first = fleet.touchdowns.first.get(t.sysid) if fleet.touchdowns is not None else None
                    if first is not None:
                        p = (*first, 0.0)
                    st.touchdown_lat_deg, st.touchdown_lon_deg = p[0], p[1]
                    st.touchdown_from_launch_m = fleet.from_launch_m(t, p[0], p[1])
                if ground and fleet.armed(t) is False and st.touchdown_s is not None:
                    st.disarmed_s = now[t.name]
                if st.disarmed_s is None and now[t.name] > deadline[t.name]:
                    st.error = (f"not landed and disarmed within {deadline[t.name] - st.sent_s:.0f} s of being "
                                "sent home")
                    say(f"{t.name} (sysid {t.sysid}): {st.error}")
            if st.disarmed_s is not None and p is not None:
                st.stop_from_launch_m = fleet.from_launch_m(t, p[0], p[1])
        if not queue and all(st.error or st.disarmed_s is not None for st in statuses.values()):
            # the roll-out: where each stands once stopped (ROLLOUT_S more vehicle seconds)
            done_at = done_at if done_at is not None else ref
            if ref - done_at >= ROLLOUT_S:
                break
        if time.monotonic() - last_print >= status_period_s:
            last_print = time.monotonic()
            say(" | ".join(f"{s.name}: {_phase(s)}" for s in statuses.values()))
        time.sleep(0.02)
    for th in sending.values():
        th.join(timeout=10.0)
    rep.duration_s = max((fleet.since(t) for t in targets), default=0.0)
    if fleet.touchdowns is not None:
        _closest(fleet, targets, statuses, rep)
    for st in statuses.values():
        if stop.is_set() and not st.landed and not st.error:
            st.error = "stopped before it landed"
        say(st.line())
    if rep.closest_m is not None:
        a, b = rep.closest_pair
        say(f"closest approach between airborne aircraft: {rep.closest_m:.1f} m ({a}-{b}, "
            f"{rep.closest_horizontal_m:.1f} m horizontally, at {rep.closest_t_s:.1f} s)")
    return rep


def _phase(s: LandStatus) -> str:
    if s.error:
        return "FAILED"
    if s.disarmed_s is not None:
        return "landed"
    if s.touchdown_s is not None:
        return "rolling out"
    return "going home" if s.sent_s is not None else "on its circle"


def _closest(fleet: _Fleet, targets: list[LandTarget], statuses: dict, rep: LandReport,
             step_s: float = 0.2) -> None:
    """Closest approach between airborne aircraft through the landing, from every position
    received: each aircraft's samples on its own clock since the landing began (its
    time_boot_ms less its clock at the start, so vehicles booted at different times compare),
    interpolated onto one time grid; airborne: above GROUND_ALT_M and not yet touched down."""
    import numpy as np

    lat0, lon0 = targets[0].land_lat_deg, targets[0].land_lon_deg
    tr = {}
    for t in targets:
        rows = fleet.touchdowns.samples.get(t.sysid) or []
        t0 = fleet.t0.get(t.name)
        if len(rows) < 2 or t0 is None:
            continue
        a = np.array(sorted(rows))
        a = a[a[:, 0] >= t0 - 1.0]
        if len(a) < 2:
            continue
        en = np.array([geodetic2enu(la, lo, 0.0, lat0, lon0, 0.0, earth=fleet.earth)[:2] for la, lo in a[:, 1:3]])
        down = statuses[t.name].touchdown_s
        tr[t.name] = (a[:, 0] - t0, en[:, 0], en[:, 1], a[:, 3], np.inf if down is None else down)
    names = sorted(tr)
    for i, na in enumerate(names):
        for nb in names[i + 1:]:
            ta, ea, nna, ha, da = tr[na]
            tb, eb, nnb, hb, db = tr[nb]
            lo, hi = max(ta[0], tb[0]), min(ta[-1], tb[-1])
            if hi <= lo:
                continue
            g = np.arange(lo, hi, step_s)
            pa = [np.interp(g, ta, v) for v in (ea, nna, ha)]
            pb = [np.interp(g, tb, v) for v in (eb, nnb, hb)]
            air = (pa[2] >= GROUND_ALT_M) & (pb[2] >= GROUND_ALT_M) & (g < da) & (g < db)
            if not air.any():
                continue
            h = np.hypot(pa[0] - pb[0], pa[1] - pb[1])
            d = np.where(air, np.hypot(h, pa[2] - pb[2]), np.inf)
            k = int(np.argmin(d))
            if rep.closest_m is None or d[k] < rep.closest_m:
                rep.closest_m, rep.closest_horizontal_m = float(d[k]), float(h[k])
                rep.closest_pair, rep.closest_t_s = (na, nb), float(g[k])


# -- the dry run's report ---------------------------------------------------------------------------

def landing_verdict(rep: dict, land: LandReport) -> None:
    """The landing into a dry-run report: rep["landing"], and a failure per aircraft not landed."""
    rep["landing"] = land.to_json()
    for s in land.failed:
        rep.setdefault("failures", []).append(f"landing: {s.line()}")
        rep["passed"] = False


def landing_markdown(land: dict) -> list[str]:
    """report.md's landing section (lines)."""
    out = ["", "## Landing", "",
           f"One at a time, {land['interval_s']:g} s apart; "
           + ("every aircraft landed and disarmed." if land.get("all_landed") else "NOT every aircraft landed."), ""]
    out += ["| aircraft | sent home s | touchdown s | disarmed s | touchdown from launch m | stopped from launch m | |",
            "|---|---|---|---|---|---|---|"]
    f = (lambda v, k=1: "-" if v is None else f"{v:.{k}f}")
    for a in land["aircraft"]:
        out.append(f"| {a['name']} | {f(a['sent_s'])} | {f(a['touchdown_s'])} | {f(a['disarmed_s'])} | "
                   f"{f(a['touchdown_from_launch_m'])} | {f(a['stop_from_launch_m'])} | "
                   f"{'landed, disarmed' if a['landed'] else 'NOT landed: ' + (a['error'] or '')} |")
    if land.get("closest_approach_m") is not None:
        a, b = land["closest_pair"]
        out += ["", f"Closest approach between airborne aircraft during the landing: "
                    f"{land['closest_approach_m']:.1f} m ({a}-{b}, {land['closest_horizontal_m']:.1f} m "
                    f"horizontally, {land['closest_t_s']:.1f} s after it began)."]
    return out
