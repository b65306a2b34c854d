"""`start_fleet`: start each aircraft on the plan's schedule, then measure, correct and phase-keep.

The orchestrator only: the schedule is `schedule`, the flown circle `circle`, the correction
decision `correct`, phase keeping `phase`; MAVLink actions are `link.start` primitives and the
mission rewrite is the project's upload + verify (+ restore on failure) machinery
(`link.upload`), so a rewritten loiter is verified item by item like any upload.

In-flight correction (scheduled start; `correct_circle`): each aircraft's circle is measured
over about one lap after it joins its circle's loiter item; when it is off the plan beyond the
stated tolerance (`correct.Tolerance`: radius 3 m, centre 5 m), the loiter item is rewritten on
the vehicle (full mission upload and read-back verify; same item count, so ArduPlane keeps
flying its in-memory copy meanwhile) and restarted with MAV_CMD_DO_SET_MISSION_CURRENT, which
ArduPlane needs before it reads the new radius (AP_Mission::replace_cmd: "no effect until the
command is restarted"). PX4 flies the new item the moment the upload completes, at the index the
upload marks current: the loiter is uploaded marked current, and PX4 (which has no
DO_SET_MISSION_CURRENT) is only confirmed on it with MISSION_SET_CURRENT, a no-op for the
current index (`correct.rewrite_upload`; flown on PX4 SITL, sitl_tests/data/px4/inflight.json).
The circle is then measured afresh and corrected again if need be (at most `max_corrections`
times). Corrections and the last measurement are in the report.
"""

from __future__ import annotations

import contextlib
import math
import signal
import statistics
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from convoy_mav.control.circle import CircleWindow, FlownCircle
from convoy_mav.control.correct import (Correction, RadiusRelation, Tolerance, arduplane_gain,
                                        corrected_item, decide, rewrite_upload)
from convoy_mav.control.phase import (FleetReference, SpeedCommander, fleet_lap_s, flown_angle,
                                      phase_speed_mps, slot_targets)
from convoy_mav.control.phase import respace as even_shifts
from convoy_mav.control.schedule import AircraftTiming, FleetTiming, Track, timing_from_plan
from convoy_mav.errors import ConvoyMavError, LinkError
from convoy_mav.geo import distance_m, geodetic2enu
from convoy_mav.link.connection import DIALECT_AUTOPILOT, GroundStation
from convoy_mav.link.errors import PrecheckError
from convoy_mav.link.protocol import MissionClient, Timeouts
from convoy_mav.link.start import (START_MODES, VehicleClock, all_at_once, arm_in_place, prepare_one,
                                   start_one, switch_to_mission, change_speed, scaled_timeouts,
                                   set_mission_current)
from convoy_mav.link.upload import (AircraftMission, PlanMissions, VehicleOutcome, write_and_verify,
                                    load_plan_missions, resolve_mapping)
from convoy_mav.missions.items import MissionItem

# "on its circle" (phase keeping, entry timing): a steady fit over at least this arc, centred
# within on_circle_tol x its radius of the loiter's centre, the newest sample on it; then it stays on its circle as
# long as it flies the loiter item (also while a rewritten loiter converges onto its new radius:
# its angle about the centre, which is what phase keeping uses, stays meaningful)
RECOGNISE_ARC_RAD = 0.25 * math.pi
# crew start: an aircraft not armed this long (at least one launch interval) after its planned
# launch is reported as not flying its slot, with what the convoy gets without it (seconds)
LAUNCH_GRACE_S = 30.0
# laps a watch goes on after its duration while a relief is still getting onto its slot (a hold
# phases by at most ~3 s a lap and waits at most 4 laps more: control.release)
RELIEF_GRACE_LAPS = 8.0
LOST_WALL_S = 1.5          # seconds of our own clock an aircraft must be silent to be lost: three times the
                           # longest stall seen in CI (0.45 s); 1.5 s is a quarter lap of vehicle time at 5x


@dataclass(frozen=True)
class CircleCorrection:
    """One rewrite of an aircraft's loiter item (times: vehicle s after T0)."""

    t_s: float
    old_radius_m: float
    new_radius_m: float
    center_shift_m: float
    reason: str
    ok: bool = True
    error: str = ""

    def to_json(self) -> dict:
        return {"t_s": round(self.t_s, 2), "old_radius_m": self.old_radius_m, "new_radius_m": self.new_radius_m,
                "center_shift_m": round(self.center_shift_m, 2), "reason": self.reason, "ok": self.ok,
                "error": self.error}


@dataclass
class AircraftStatus:
    name: str
    sysid: int
    started: bool = False
    released: bool = False
    t0_vehicle_s: float | None = None     # this vehicle's clock at T0 (its start)
    time_scale: float | None = None       # its clock's rate against ours at T0 (SITL's speed-up)
    ahead_s: float | None = None          # + ahead of its planned point on the circle, - behind
    radial_error_m: float | None = None   # distance from the planned centre - planned radius
    speed_cmd_mps: float | None = None
    entries_s: list[float] = field(default_factory=list)   # convoy-disk entries, s after T0
    speed_failures: int = 0               # DO_CHANGE_SPEED never acknowledged (sent again later)
    error: str = ""
    flown: FlownCircle | None = None      # newest steady one-lap measurement of the flown circle
    corrections: list[CircleCorrection] = field(default_factory=list)
    phase: str = ""                       # what it is doing (its mission item's role): climbing, holding ...
    hold_phase_s: float | None = None     # holding: its passes of the exit point against the beat (+ late)
    release_t_s: float | None = None      # when it was released from its hold (s after T0)
    release_phase_s: float | None = None  # ... that far off the beat (+ late)
    release_laps_late: int = 0            # laps after its planned release (a late launch waits)
    relief: bool = False                  # a relief sortie (missions.relief_sorties): launched later
    retired_s: float | None = None        # relieved: sent home at (s after T0), off its slot since
    landed: bool = False                  # relieved: on the ground, disarmed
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
    correct_circle: bool = False
    tolerance: Tolerance = Tolerance()
    retimed_lap_s: float | None = None     # lap the spacing was last re-timed to (measured)
    release_by: str = "position"           # holds released "position" (on the re-timed beat) | "clock"
    # after a re-timing: per aircraft (a planned convoy-disk entry, s after T0; the lap, s) of
    # the timeline as re-timed, for judging the entries flown after it
    retimed_entries: dict[str, tuple[float, float]] = field(default_factory=dict)
    # (t_s after T0, every aircraft then not flying its slot): each time one more was found
    missing: list[tuple[float, list[str]]] = field(default_factory=list)
    lost: list[tuple[float, str, str]] = field(default_factory=list)   # (t_s, name, why)
    # (t_s, the aircraft still flying, slot -> s later than planned): each re-spacing ({}: the plan's)
    respaced: list[tuple[float, list[str], dict[str, float]]] = field(default_factory=list)
    slot_shift_s: dict[str, float] = field(default_factory=dict)   # aircraft -> s its re-spaced slot is later
    swaps: list = field(default_factory=list)     # control.relief.Swap: each relief in flight

    def status(self, name: str) -> AircraftStatus:
        return next(s for s in self.statuses if s.name == name)

    def entry_spacing(self) -> list[tuple[str, str, float, float]]:
        """(a, b, planned_s, measured_s) between consecutive first entries into the convoy disk."""
        order = sorted((s for s in self.statuses if self.planned_first_entry_s.get(s.name) is not None),
                       key=lambda s: self.planned_first_entry_s[s.name])
        out = []
        for a, b in zip(order, order[1:]):
            if a.entries_s and b.entries_s:
                planned = self.planned_first_entry_s[b.name] - self.planned_first_entry_s[a.name]
                # first entries a whole lap apart from the plan's (one joined a lap early or late:
                # a late launch waits a lap on its hold) are the same slot: compare within a lap,
                # the lap flown once it was measured (the spacing is re-timed to it)
                d = b.entries_s[0] - a.entries_s[0]
                lap = self.lap_s
                # (released on the clock, as a plan without a crew brief is, the entries keep the
                # plan's own times: nothing was re-timed to the beat, so neither is the spacing)
                if self.retimed_lap_s and self.release_by == "position":
                    planned *= self.retimed_lap_s / self.lap_s
                    lap = self.retimed_lap_s
                measured = planned + ((d - planned + 0.5 * lap) % lap - 0.5 * lap) if lap > 0 else d
                out.append((a.name, b.name, planned, measured))
        return out

    def in_flight(self, name: str) -> dict:
        """The measured flown circle and the corrections made, JSON-ready (dry-run report)."""
        s = self.status(name)
        return {"measured": s.flown.to_json() if s.flown else None,
                "corrections": [c.to_json() for c in s.corrections]}


def _wrap_angle(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def phase_of(role: str, rel_alt_m: float) -> str:
    """An aircraft's phase in words from its current mission item's role (plan.json timeline)."""
    if role in ("home", "takeoff", "speed", "departure", "staging_arrive"):
        return "taking off" if role in ("home", "takeoff") and rel_alt_m < 5.0 else "climbing"
    if role == "staging":
        return f"holding {rel_alt_m:.0f} m"
    if role == "join":
        return "released"
    if role == "circle":
        return "joined"
    if role.startswith("land"):
        return "landing"
    return "en route"


def format_status(t_s: float, statuses: list[AircraftStatus], spacing: list[str]) -> str:
    parts = [f"T0+{t_s:7.1f}s"]
    waiting = sum(1 for s in statuses if s.relief and not s.started and not s.error)
    landed = sum(1 for s in statuses if s.landed)
    for s in statuses:
        if (s.relief and not s.started and not s.error) or s.landed:
            continue                   # a relief still on the ground, a relieved one home: counted below
        if s.retired_s is not None:
            parts.append(f"{s.name}: home")
        elif s.error:
            parts.append(f"{s.name}: FAILED")
        elif not s.started:
            parts.append(f"{s.name}: on the ground")
        elif s.ahead_s is None:
            hold = (f" {s.hold_phase_s:+.1f}s" if s.hold_phase_s is not None and s.phase.startswith("holding")
                    and s.release_t_s is None else "")
            parts.append(f"{s.name}: {s.phase or 'en route'}{hold}")
        else:
            v = f" v={s.speed_cmd_mps:.1f}" if s.speed_cmd_mps is not None else ""
            parts.append(f"{s.name}: {s.ahead_s:+6.1f}s{v}")
    if spacing:
        parts.append("spacing " + " ".join(spacing))
    if waiting or landed:
        parts.append(f"reliefs waiting {waiting}, relieved landed {landed}")
    return " | ".join(parts)


def circle_item(items: tuple[MissionItem, ...] | list[MissionItem], a: AircraftTiming) -> int | None:
    """Index of the protection circle's loiter item: the timeline's, else the last loiter."""
    if a.circle_seq is not None and 0 <= a.circle_seq < len(items):
        return a.circle_seq
    loiters = [i for i, it in enumerate(items) if it.command in (17, 18, 19, 31)]
    return loiters[-1] if loiters else None


def bank_limited_radius_m(plan: dict, a: AircraftTiming) -> float | None:
    """The tightest circle the airframe turns at its bank limit and top airspeed (metres):
    v_max^2 / (g tan(max_bank)) from plan.json's scenario; no correction commands less. (Not the
    plan's turn radius, which adds a tracking margin the correction may use.)"""
    sc = ((plan.get("scenario") or {}).get("aircraft") or {})
    bank = sc.get("max_bank_deg")
    if not bank:
        return None
    v = max(a.airspeed_max_mps, a.airspeed_mps)
    return v * v / (9.80665 * math.tan(math.radians(float(bank))))


class _Circle:
    """One aircraft's flown-circle measurement and correction state."""

    def __init__(self, a: AircraftTiming, am: AircraftMission, lap_s: float, tol: Tolerance,
                 min_radius_m: float | None, max_corrections: int):
        self.a, self.tol, self.min_radius_m = a, tol, min_radius_m
        self.items = list(am.items)
        self.seq = circle_item(self.items, a)
        self.window = CircleWindow(a.center_lat_deg, a.center_lon_deg, settle_s=lap_s / 16.0,
                                   keep_s=1.5 * lap_s, refit_s=lap_s / 24.0, earth=a.earth)
        self.recent_s = lap_s / 6.0         # the newest stretch tried alone (RECOGNISE_ARC_RAD+)
        self.relation = RadiusRelation()
        self.left = max_corrections
        self.busy = False
        self.fit: FlownCircle | None = None       # steady one-lap fit of the circle flown now
        self.held: FlownCircle | None = None      # the fit that recognised it on its circle
        self.alt_amsl_m: float | None = None      # newest altitude on the loiter, m AMSL

    def decide(self, fit: FlownCircle) -> Correction | None:
        if self.busy or self.left <= 0 or self.seq is None:
            return None
        gain = arduplane_gain(self.alt_amsl_m) if self.a.autopilot == "ardupilot" and self.alt_amsl_m else None
        return decide(fit, planned_radius_m=self.a.radius_m, item=self.items[self.seq],
                      autopilot=self.a.autopilot, relation=self.relation, tol=self.tol,
                      min_radius_m=self.min_radius_m, gain=gain)


def _rewrite_loiter(client: MissionClient, pm: PlanMissions, am: AircraftMission, c: _Circle,
                    corr: Correction) -> str:
    """Rewrite the circle's loiter item on the vehicle (upload, read back, compare; the old
    mission restored on failure) and restart it. '' on success, else what failed."""
    items = list(c.items)
    items[c.seq] = corrected_item(items[c.seq], corr, c.a.autopilot, earth=c.a.earth)
    upload, restart = rewrite_upload(items, c.seq, c.a.autopilot)
    out = VehicleOutcome(am.name, client.sysid)
    write_and_verify(replace(am, items=tuple(upload)), client, pm, out, 3, lambda *_: None,
                       threading.Event(), 0.0)
    if out.status != "verified":
        return f"rewrite not verified: {out.reason}; vehicle holds {out.holds}"
    c.items = items
    try:
        if restart:            # ArduPlane: the new item is read only when it is restarted
            set_mission_current(client, c.seq)
        else:
            # PX4 flies it already; confirmed current by MISSION_SET_CURRENT, a no-op for the
            # current index (handle_mission_set_current publishes the same mission, which
            # MissionBase::checkMissionDataChanged ignores)
            client.set_current(c.seq)
    except ConvoyMavError as exc:
        return f"rewritten, but not {'restarted' if restart else 'confirmed current'}: {exc}"
    return ""


class _Session:
    """The connected fleet and everything measured on it; `start_fleet` drives it."""

    def __init__(self, gs: GroundStation, pm: PlanMissions, found: dict, ft: FleetTiming, opts: dict):
        self.pm, self.found, self.ft, self.o = pm, found, ft, opts
        self._role_cache: dict[str, dict[int, str]] = {}
        self.by_name = {a.name: a for a in ft.aircraft}
        self.links = {a.name: found[a.sysid][0] for a in ft.aircraft}
        self.clocks = {a.name: VehicleClock(self.links[a.name], a.sysid, opts["time_scale"]) for a in ft.aircraft}
        self.tracks = {a.name: Track(a, ft) for a in ft.aircraft}
        self.clients: dict[str, MissionClient] = {}
        self.statuses = [AircraftStatus(a.name, a.sysid) for a in ft.aircraft]
        self.st = {s.name: s for s in self.statuses}
        self.t0: dict[str, float] = {}
        self.threads: list[threading.Thread] = []
        lap = opts["lap_s"] or ft.lap_s
        ams = {am.name: am for am in pm.aircraft}
        self.ams = ams
        self.circles = {a.name: _Circle(a, ams[a.name], self.tracks[a.name].lap_s, opts["tolerance"],
                                        bank_limited_radius_m(pm.plan, a), opts["max_corrections"])
                        for a in ft.aircraft}
        self.fleet_ref = FleetReference(opts["settle_s"] if opts["settle_s"] is not None else lap / 4.0,
                                        opts["stale_s"] if opts["stale_s"] is not None else lap / 8.0)
        self.speeds = {a.name: SpeedCommander(a, opts["speed_interval_s"], opts["speed_step_mps"])
                       for a in ft.aircraft}
        self.last_pos_t: dict[str, int] = {}
        self.lost_why: dict[str, str] = {}      # aircraft found lost (lost()), and why
        self.shift_s: dict[str, float] = {}     # slot -> s later than planned (respace())
        # one circle for the whole fleet: its aircraft cannot pass each other (reslot, respace)
        self._shared = len({(a.center_lat_deg, a.center_lon_deg, a.radius_m, a.direction) for a in ft.aircraft}) == 1
        from convoy_mav.control.relief_fleet import Reliefs
        self.missing: set[str] = set()          # not flying its slot (the monitor's, for holders())
        self.reliefs = Reliefs(self, {a.name: a.sysid for a in ft.aircraft})
        self.n_slots = len(self.reliefs.firsts) if self.reliefs else len(ft.aircraft)

    def shift_of(self, name: str) -> float:
        """Seconds later than planned the slot `name` holds is since a re-spacing (respace)."""
        return self.shift_s.get(getattr(self, "slot_of", {}).get(name, name), 0.0)

    def holders(self) -> list[str]:
        """The aircraft holding a slot now (reliefs: one per slot; else every aircraft)."""
        if self.reliefs:
            return self.reliefs.holders(self.missing)
        return [a.name for a in self.ft.aircraft]

    # -- connection -------------------------------------------------------------------------
    def wait_clocks(self, position_rate_hz: float, timeouts: Timeouts, discover_timeout_s: float) -> None:
        """Position stream asked for, every vehicle clock's rate measured, clients scaled to it."""
        for a in self.ft.aircraft:
            self.links[a.name].send(lambda mav, a=a: mav.command_long_send(
                a.sysid, self.found[a.sysid][1].compid, 511, 0, 33, 1e6 / position_rate_hz, 0, 0, 0, 0, 0))
        deadline = time.monotonic() + discover_timeout_s + 2.0
        # every clock sampled each round (now_s starts its rate measurement): no short-circuit
        while (any([c.now_s() is None for c in self.clocks.values()])
               or any(not c.settled for c in self.clocks.values())) and time.monotonic() < deadline:
            time.sleep(0.05)
        for a in self.ft.aircraft:
            if self.clocks[a.name].now_s() is None:
                raise LinkError(f"sysid {a.sysid}: no time_boot_ms (SYSTEM_TIME / GLOBAL_POSITION_INT) "
                                f"received; cannot keep the schedule in vehicle time")
        # retries worth the same vehicle time on a sped-up fleet (link.start docstring)
        self.clients = {a.name: MissionClient(self.found[a.sysid][0], a.sysid, self.found[a.sysid][1].compid,
                                              scaled_timeouts(timeouts, self.clocks[a.name].rate))
                        for a in self.ft.aircraft}
        # the stream request again, acknowledged this time (sent once on a lossy link it may be
        # lost; not fatal: the vehicle's default rate still times it, only coarser)
        for a in self.ft.aircraft:
            try:
                self.clients[a.name].command(511, (33, 1e6 / position_rate_hz), "MAV_CMD_SET_MESSAGE_INTERVAL")
            except ConvoyMavError:
                pass

    def since_t0(self, name: str) -> float:
        return self.clocks[name].now_s() - self.t0[name]

    def info(self, name: str):
        return self.found[self.by_name[name].sysid][1]

    # -- start ------------------------------------------------------------------------------
    def start(self, start_mode: str, arm_timeout_s: float) -> None:
        """T0 on each vehicle's own clock: common start arms all, then all into AUTO at once;
        the scheduled start prepares each (ArduPlane: AUTO on the ground) and starts it later."""
        names = list(self.by_name)
        if start_mode == "crew":
            # the crew arms and launches each aircraft; T0 is its first take-off (crew_launched)
            self.t0 = {n: self.clocks[n].now_s() for n in names}
            self.crew_t0_set = False
        elif start_mode == "common":
            errs = all_at_once(names, lambda n: arm_in_place(self.clients[n], self.info(n), self.by_name[n],
                                                               arm_timeout_s))
            if errs:
                raise LinkError("no aircraft was started; any that armed are still on the ground",
                                reasons=[f"{n}: {e}" for n, e in errs.items()])
            self.t0 = {n: self.clocks[n].now_s() for n in names}
            errs = all_at_once(names, lambda n: switch_to_mission(self.clients[n], self.by_name[n]))
            for n in names:
                self.st[n].started, self.st[n].error = n not in errs, errs.get(n, "")
        else:
            prep_errors = []
            for n in names:
                try:
                    prepare_one(self.clients[n], self.info(n), self.by_name[n])
                except ConvoyMavError as exc:
                    prep_errors.append(str(exc))
            if prep_errors:
                raise LinkError("no aircraft was started", reasons=prep_errors)
            self.t0 = {n: self.clocks[n].now_s() for n in names}   # a delayed one starts later on it
        for n in names:
            self.st[n].t0_vehicle_s = self.t0[n]
            self.st[n].time_scale = self.clocks[n].rate

    def crew_launched(self, name: str) -> bool:
        """Crew start: the aircraft is armed (the crew launched it, or it was flying its mission
        already when start began: taken as it is). The first take-off seen sets T0 so that this
        aircraft's planned launch (plan.json start_s) is now."""
        a = self.by_name[name]
        info = self.links[name].vehicles().get(a.sysid)
        if info is None or not info.armed:
            return False
        if not getattr(self, "crew_t0_set", True):
            self.crew_t0_set = True
            pos = self.links[name].latest(a.sysid, "GLOBAL_POSITION_INT")
            airborne = pos is not None and pos.relative_alt > 10_000      # mm: already flying
            if not airborne:
                for n in self.by_name:
                    self.t0[n] = self.clocks[n].now_s() - a.start_s
                    self.st[n].t0_vehicle_s = self.t0[n]
        return True

    def spawn(self, name: str, what: Callable[[], None], flag: str | None) -> None:
        def act():
            try:
                what()
                if flag:
                    setattr(self.st[name], flag, True)
            except ConvoyMavError as exc:
                self.st[name].error = str(exc)
        th = threading.Thread(target=act, daemon=True, name=f"{flag or 'action'} {name}")
        th.start()
        self.threads.append(th)

    def _roles(self, name: str) -> dict[int, str]:
        """Mission item -> its role in the plan's timeline (takeoff, staging, join, circle ...)."""
        if name not in self._role_cache:
            ac = next((x for x in self.pm.plan.get("aircraft", []) if x.get("name") == name), {})
            self._role_cache[name] = {int(it["seq"]): str(it.get("role", ""))
                                      for it in (ac.get("timeline") or {}).get("items") or []}
        return self._role_cache[name]

    # -- the hold ---------------------------------------------------------------------------
    def hold_releases(self) -> dict:
        from convoy_mav.control.release import HoldRelease, holds_from_plan

        limits = {a.name: (a.airspeed_min_mps, a.airspeed_max_mps) for a in self.ft.aircraft}
        self._hold_pos_t: dict[str, int] = {}
        self._hold_speed: dict[str, tuple[float, float]] = {}
        self._beat_offset: float | None = None
        self.beat_lap_s: float | None = None     # the circle's lap as measured (retime), once known
        # how far off its beat a pass may be and still go: a quarter of the entry spacing (0.5-2 s;
        # the default's 5.5 s spacing: 1.4 s, 30 m along the circle) -- phase keeping on the circle
        # takes out the rest. Holding out for less cost ArduPlane SITL laps: its TECS answers an
        # airspeed step in 8-10 s, and only 4 of 22 lab aircraft were released within 8 s of plan
        spacing = float((self.pm.plan.get("missions") or {}).get("entry_spacing_s") or 0.0)
        tol = max(0.5, min(2.0, 0.25 * spacing)) if spacing > 0 else 0.5
        # after 4 laps more (a launch half a lap late takes ~3 to phase at the speed limits) a pass
        # is let go within half the time the entry spacing leaves beyond the minimum separation
        # on the circle; never farther off (a late aircraft forced off at +4.3 s came 35 m from
        # its neighbour on the fake)
        v = float(self.pm.plan.get("loiter_tas_mps") or self.ft.aircraft[0].airspeed_mps)
        sc = self.pm.plan.get("scenario")
        min_sep = float(((sc.get("plan") or {}) if isinstance(sc, dict) else {}).get("min_separation_m") or 50.0)
        safe = 0.5 * (spacing - min_sep / v) if spacing > 0 and v > 0 else tol
        self._holds = {n: HoldRelease(h, release_tolerance_s=tol, max_extra_laps=4, safe_tolerance_s=safe)
                       for n, h in holds_from_plan(self.pm.plan, limits).items()}
        return self._holds

    def slot_phase_s(self, name: str, t_pass_s: float) -> float:
        """Seconds a pass of the hold's exit at t_pass_s would put the aircraft behind (+) or
        ahead (-) of its slot: the slot's planned point on the circle (control.schedule.Track,
        re-timed to the lap flown) when the aircraft reaches its join after the leg from E."""
        leg_s, th_j = self._join_geometry(name)
        tr = self.tracks[name]
        a = self.by_name[name]
        # the leg is flown at the pace the circle is: re-timed to the lap flown, it scales alike
        leg_s *= tr.lap_s / (a.lap_flown_s or self.ft.lap_s or tr.lap_s)
        d = _wrap_angle(a.direction * (th_j - tr.planned_angle(t_pass_s + leg_s)))
        return -d / (2.0 * math.pi) * tr.lap_s

    def _join_geometry(self, name: str) -> tuple[float, float]:
        """(leg E -> J in seconds, J's angle about the circle centre) from plan.json."""
        cache = self.__dict__.setdefault("_join_geo", {})
        if name not in cache:
            ac = next(x for x in self.pm.plan["aircraft"] if x["name"] == name)
            r = next(x for x in self.pm.plan.get("schedule") or [] if x.get("name") == name)
            ev = {e["name"]: e for e in (ac.get("timeline") or {}).get("events") or []}
            j = ev["join"]
            cache[name] = (float(r["join_s"]) - float(r["release_s"]),
                           math.atan2(float(j["n_m"]) - float(ac["center_n_m"]), float(j["e_m"]) - float(ac["center_e_m"])))
        return cache[name]

    def hold_step(self, name: str, hr) -> None:
        """Feed the newest position of a holding aircraft to its release; act on what it decides."""
        a, s = self.by_name[name], self.st[name]
        pos = self.links[name].latest(a.sysid, "GLOBAL_POSITION_INT", max_age_s=2.0)
        if pos is None or self._hold_pos_t.get(name) == pos.time_boot_ms:
            return
        self._hold_pos_t[name] = pos.time_boot_ms
        t_s = pos.time_boot_ms / 1000.0 - self.t0[name]
        cur = self.links[name].latest(a.sysid, "MISSION_CURRENT")
        ft = self.ft
        e, n, _u = geodetic2enu(pos.lat / 1e7, pos.lon / 1e7, 0.0, ft.convoy_lat_deg, ft.convoy_lon_deg, 0.0,
                                earth=a.earth)
        from convoy_mav.control.release import fleet_offset_s

        offset = fleet_offset_s(self._holds, self._beat_offset)
        # once aircraft fly the circle, the beat is where they are: the fleet's median timing
        # error against the (re-timed) tracks, not the offset frozen at the first release, which
        # the fleet leaves behind when the lap flown is not the plan's (the fake: 3 % short, a
        # late aircraft released on the frozen beat joined 3.7 s off its slot, 39 m from the next)
        now = {n: self.since_t0(n) for n in self.by_name if self.st[n].started and not self.st[n].error}
        ref = self.fleet_ref.reference_s(now)
        if ref is not None and self._beat_offset is not None:
            offset = -ref
        step = hr.step(t_s, e, n, int(cur.seq) if cur is not None else None, offset_s=offset,
                       beat_s=self.tracks[name].lap_s, phase_of=lambda tp: self.slot_phase_s(name, tp))
        s.hold_phase_s = step.phase_error_s
        client = self.clients[name]
        if step.release and self._beat_offset is None:
            self._beat_offset = offset          # the fleet's beat, from the first release on
        if step.release:
            s.release_t_s, s.release_phase_s = t_s, step.phase_error_s
            s.release_laps_late = int(round((step.target_s - hr.h.release_s) / hr.h.lap_s)) if step.target_s else 0
            seq, v0 = hr.h.release_seq, hr.h.airspeed_mps
            changed = self._hold_speed.get(name, (0.0, v0))[1] != v0

            def go():
                client.set_current(seq)
                if changed:                  # fly the leg to the join at the planned airspeed
                    try:
                        change_speed(client, v0)
                    except ConvoyMavError:
                        s.speed_failures += 1
            self.spawn(name, go, "released")
            return
        if step.speed_mps is None:
            return
        last_t, last_v = self._hold_speed.get(name, (-1e9, hr.h.airspeed_mps))
        if abs(step.speed_mps - last_v) >= 0.3 and t_s - last_t >= 1.5:
            self._hold_speed[name] = (t_s, step.speed_mps)
            s.speed_cmd_mps = step.speed_mps
            def phase_speed(v=step.speed_mps):
                try:
                    change_speed(client, v)
                except ConvoyMavError:
                    s.speed_failures += 1      # not fatal: the next step asks again
                    self._hold_speed[name] = (-1e9, last_v)
            self.spawn(name, phase_speed, None)

    # -- measuring --------------------------------------------------------------------------
    def sample(self, a: AircraftTiming, report: StartReport, correct: bool) -> bool:
        """Take the aircraft's newest position, if new; True when it is on its circle."""
        s, c = self.st[a.name], self.circles[a.name]
        pos = self.links[a.name].latest(a.sysid, "GLOBAL_POSITION_INT", max_age_s=2.0)
        if pos is None or self.last_pos_t.get(a.name) == pos.time_boot_ms:
            return False
        self.last_pos_t[a.name] = pos.time_boot_ms
        t_s = pos.time_boot_ms / 1000.0 - self.t0[a.name]        # the sample's own vehicle time
        lat, lon = pos.lat / 1e7, pos.lon / 1e7
        # on its loiter item: a transit leg may cross the circle, and must not be measured
        cur = self.links[a.name].latest(a.sysid, "MISSION_CURRENT")
        on_item = c.seq is None or (cur is not None and cur.seq >= c.seq)
        if cur is not None:
            s.phase = phase_of(self._roles(a.name).get(int(cur.seq), ""), pos.relative_alt / 1000.0)
        e, n = c.window.add(t_s, lat, lon, on_item)
        if on_item:
            c.alt_amsl_m = pos.alt / 1000.0
        s.radial_error_m = math.hypot(e, n) - a.radius_m
        tol = self.o["tolerance"]
        fit = c.window.measure(t_s, tol.rms_limit_m, recent_s=c.recent_s)
        if fit is not None and fit.steady(tol.rms_limit_m(fit.radius_m), tol.min_arc_rad, tol.max_drift_m):
            s.flown = c.fit = fit
            if correct:
                self.maybe_correct(a, fit, t_s)
        # on its circle: from the flown geometry (never the planned radius), then held while
        # it flies the loiter item
        if not on_item:
            c.held = None
        elif c.window.on_circle(fit, max_rms_m=tol.rms_limit_m(fit.radius_m) if fit else 0.0,
                                min_arc_rad=RECOGNISE_ARC_RAD,
                                off_tol_m=self.o["on_circle_tol"] * (fit.radius_m if fit else 0.0),
                                on_tol_m=tol.rms_limit_m(fit.radius_m) if fit else 0.0):
            c.held = fit
        on_circle = c.held is not None
        fit = fit or c.held                 # after a rewrite: the centre measured before it
        ft = self.ft
        if ft.convoy_lat_deg is not None and ft.convoy_radius_m:
            gap = distance_m(lat, lon, ft.convoy_lat_deg, ft.convoy_lon_deg) - ft.convoy_radius_m
            # entries are timed on the circle's loiter item (from the timeline, else the
            # mission's last loiter) or, without one, once the track is a steady circle
            timed = on_item and (c.seq is not None or on_circle)
            if timed and s._last is not None and s._last[1] > 0 >= gap and t_s > s._last[0]:
                f = s._last[1] / (s._last[1] - gap)     # crossing interpolated between the samples
                s.entries_s.append(s._last[0] + f * (t_s - s._last[0]))
            s._last = (t_s, gap)
        if not on_circle:
            s.ahead_s = None                            # still en route to its circle
            self.fleet_ref.update(a.name, t_s, None)
            return False
        s.ahead_s = self.tracks[a.name].ahead_s(flown_angle(e, n, fit), t_s)
        self.fleet_ref.update(a.name, t_s, s.ahead_s)
        report.samples.append((t_s, a.name, s.ahead_s))
        return True

    def maybe_correct(self, a: AircraftTiming, fit: FlownCircle, t_s: float) -> None:
        c = self.circles[a.name]
        corr = c.decide(fit)
        if corr is None:
            return
        c.busy = True
        c.left -= 1
        s = self.st[a.name]

        def work():
            err = ""
            try:
                err = _rewrite_loiter(self.clients[a.name], self.pm, self.ams[a.name], c, corr)
            except ConvoyMavError as exc:
                err = str(exc)
            finally:
                c.window.restart(self.since_t0(a.name))     # measure the new circle afresh
                c.fit = None
                c.busy = False
            s.corrections.append(CircleCorrection(t_s, corr.old_radius_m, corr.new_radius_m,
                                                  math.hypot(corr.center_shift_east_m, corr.center_shift_north_m),
                                                  corr.reason, not err, err))
            out = self.o["out"]
            print(f"{a.name}: {corr.reason}: loiter item {c.seq} "
                  + (f"rewritten {corr.old_radius_m:g} -> {corr.new_radius_m:g} m" if not err else f"NOT corrected: {err}"),
                  file=out, flush=True)
        th = threading.Thread(target=work, daemon=True, name=f"correct {a.name}")
        th.start()
        self.threads.append(th)

    def retimed_entries(self, report: StartReport) -> None:
        """The planned first-entry point of each aircraft, timed on its re-timed track (of the
        slot it kept: phase keeping re-slots an aircraft rather than pass a neighbour)."""
        slot_of = getattr(self, "slot_of", {})
        if report.retimed_lap_s is None and not self.shift_s and all(k == v for k, v in slot_of.items()):
            return
        for a in self.ft.aircraft:
            b = self.by_name.get(slot_of.get(a.name, a.name), a)
            if b.first_entry_s is None or a.name not in self.t0:
                continue
            angle = Track(b, self.ft).planned_angle(b.first_entry_s)     # where the plan enters
            tr = self.tracks[b.name]
            t_end = self.since_t0(a.name)
            # re-spaced after a loss: that slot is this much later (keyed by slot, not aircraft)
            shift = self.shift_s.get(b.name, 0.0)
            report.retimed_entries[a.name] = (t_end + tr.ahead_s(angle, t_end) + shift, tr.lap_s)
            if shift:
                report.slot_shift_s[a.name] = shift

    def retime(self, report: StartReport) -> None:
        """Spacing re-timed for the lap actually flown: every track at one instant, one lap."""
        laps = [c.fit.lap_s for c in self.circles.values() if c.fit is not None and not c.busy]
        cur = next(iter(self.tracks.values())).lap_s
        lap = fleet_lap_s(laps, cur)
        if lap is None:
            return
        now = min(self.since_t0(n) for n in self.tracks)
        for tr in self.tracks.values():
            tr.retime(lap, now)
        report.retimed_lap_s = lap

    # -- an aircraft that does not fly ---------------------------------------------------------
    def not_flying(self, crew: bool, known: set[str]) -> set[str]:
        """Aircraft newly found not flying their slot: refused by the vehicle, or (crew start)
        not taken off one launch interval (at least LAUNCH_GRACE_S) after their planned launch."""
        interval = float((self.pm.plan.get("crew") or {}).get("interval_s") or 0.0)
        grace = max(LAUNCH_GRACE_S, interval)
        out = set()
        for a in self.ft.aircraft:
            s = self.st[a.name]
            if a.name in known or not self.t0:
                continue
            if s.error or (crew and not s.started and self.since_t0(a.name) > a.start_s + grace):
                out.add(a.name)
        return out

    def lost(self, known: set[str]) -> dict[str, str]:
        """Aircraft on their circle newly found lost, with why: silent (no position for
        lost_after_s vehicle seconds, a quarter lap by default), out of the mission (a mode other
        than AUTO: RTL, a failsafe, a pilot), or a battery below battery_reserve_pct (SYS_STATUS).
        Nothing is sent to them: start only says so."""
        from convoy_mav.link.start import ARDUPLANE_AUTO, PX4_AUTO_MISSION, mode_name

        after = self.o.get("lost_after_s") or max(5.0, 0.25 * self.ft.lap_s)
        reserve = float(self.o.get("battery_reserve_pct") or 0.0)
        out: dict[str, str] = {}
        for a in self.ft.aircraft:
            s = self.st[a.name]
            if a.name in known or s.error or not s.started or s.ahead_s is None:
                continue                      # judged once it has flown its slot
            link = self.links[a.name]
            seen = link.latest_time(a.sysid, "GLOBAL_POSITION_INT")
            rate = self.clocks[a.name].rate or 1.0
            # silent this many vehicle seconds and at least LOST_WALL_S of ours: a fleet sped up
            # 20x on a busy host can go 0.5 s without a word (the README's worked example in CI)
            silent = None if seen is None else time.monotonic() - seen
            if silent is not None and silent * rate > after and silent > LOST_WALL_S:
                out[a.name] = f"no position for {silent * rate:.0f} s (its link, or the aircraft)"
                continue
            info = link.vehicles().get(a.sysid)
            auto = ARDUPLANE_AUTO if a.autopilot == "ardupilot" else PX4_AUTO_MISSION
            if info is not None and info.custom_mode != auto:
                mode = mode_name(a.autopilot, info.custom_mode)
                out[a.name] = f"left its mission: mode {mode}{'' if info.armed else ', disarmed'}"
                continue
            bat = link.latest(a.sysid, "SYS_STATUS", max_age_s=10.0)
            if bat is not None and 0 <= bat.battery_remaining < reserve:
                out[a.name] = f"battery {bat.battery_remaining} %, below the {reserve:g} % reserve"
        return out

    def missing_line(self, newly: set[str], missing: set[str], crew: bool) -> str:
        """One line: who is not flying, and what the convoy gets without them (control.missing)."""
        from convoy_mav.control.missing import empty_slots

        # one per slot: its holder now (a relief not yet flying is not a slot of its own)
        order = sorted((self.by_name[n] for n in self.holders()),
                       key=lambda a: (a.first_entry_s is None, (a.first_entry_s or 0.0) % self.ft.lap_s))
        plan = self.pm.plan
        e = empty_slots(float(plan.get("lap_s") or self.ft.lap_s), float(plan.get("dwell_s") or 0.0),
                        len(order), int(plan.get("n_required") or len(order)),
                        {i for i, a in enumerate(order) if a.name in missing})
        def why_one(n: str) -> str:
            if n in self.lost_why:
                return f"{n} lost at +{self.since_t0(n):.0f} s: {self.lost_why[n]}"
            if crew and not self.st[n].error:
                return f"{n} has not taken off by +{self.since_t0(n):.0f} s (its launch +{self.by_name[n].start_s:.0f} s)"
            return f"{n} refused"
        why = ", ".join(why_one(n) for n in sorted(newly))
        return f"{why}: its slot stays empty; {e.sentence()}"

    def respace(self, flying: list[str], unseen: list[str] = ()) -> dict[str, float] | str | None:
        """Space the slots the `flying` aircraft keep evenly again round the shared circle
        (phase.respace; all planned aircraft flying: the plan's slots, {}). Returns the shifts (s,
        + later) phase keeping now steers to; why it does not, when an `unseen` aircraft (lost
        silent: it may still fly its slot) would be nearer a moved slot than the minimum
        separation; None when there is nothing to space (circles of their own, under two left)."""
        if not self._shared or len(flying) < 2:
            self.shift_s = {}
            return None
        slot_of = getattr(self, "slot_of", {})
        kept = [slot_of.get(n, n) for n in flying]
        if len(kept) == self.n_slots:
            self.shift_s = {}
            return {}
        t, tr0 = self.since_t0(flying[0]), self.tracks[kept[0]]
        lap = tr0.lap_s

        def place(slot: str) -> float:
            return (-tr0.ahead_s(self.tracks[slot].planned_angle(t), t)) % lap
        slots = {s: place(s) for s in kept}
        shifts = even_shifts(slots, lap)
        v = float(self.pm.plan.get("loiter_tas_mps") or self.ft.aircraft[0].airspeed_mps)
        # the plan's horizontal minimum (plan.json min_separation_m is the spacing on the circle)
        min_sep_s = float((self.pm.plan.get("separation") or {}).get("min_horizontal_m") or 50.0) / v
        for u in unseen:
            pu = place(slot_of.get(u, u))
            near = min(abs((slots[s] + shifts[s] - pu + 0.5 * lap) % lap - 0.5 * lap) for s in kept)
            if near < min_sep_s:
                return (f"not re-spaced: {u} is silent and may still fly its slot; a moved slot would pass "
                        f"{near * v:.0f} m from it (minimum {min_sep_s * v:.0f} m)")
        self.shift_s = shifts
        return dict(shifts)

    # -- phase keeping ----------------------------------------------------------------------
    def slot_ahead(self, now: dict[str, float]) -> dict[str, float]:
        """On one shared circle: each settled aircraft's timing error (s, + ahead) against the
        slot it keeps (phase.reslot: the order round the circle is kept, so no aircraft is steered
        through its neighbour; one far off its slot takes the one its place makes its own, and
        the aircraft between shift up); {} otherwise (circles of their own: nobody to pass)."""
        if not self._shared:
            return {}
        holding = set(self.holders())      # a relief still beside the one it relieves is not spaced
        on = [n for n in now if n in holding and self.st[n].ahead_s is not None and self.fleet_ref.settled(n, now[n])]
        if len(on) < 2:
            return {}
        t, tr0 = now[on[0]], self.tracks[on[0]]
        lap = tr0.lap_s
        held = getattr(self, "slot_of", {})
        # where each planned point is, as time behind on[0]'s: the aircraft's own (its ahead_s is
        # against it) and the slot's it holds (not its own once re-slotted)
        place = {n: (-tr0.ahead_s(self.tracks[n].planned_angle(t), t)) % lap
                 for n in {*on, *(held.get(n, n) for n in on)}}
        kept, ahead = slot_targets({n: place[n] for n in on}, {n: self.st[n].ahead_s for n in on},
                                   held, place, self.shift_s, lap)
        self.slot_of = {**held, **kept}
        return ahead

    def keep_phase(self, fresh: list[AircraftTiming], report: StartReport, horizon_s: float) -> None:
        now = {a.name: self.since_t0(a.name) for a in self.ft.aircraft
               if self.st[a.name].started and not self.st[a.name].error and self.st[a.name].retired_s is None}
        # "with respect to the other UAVs" (section IV): the spacing is what matters, so the
        # reference is the fleet's (settled, fresh) median timing error
        ref = self.fleet_ref.reference_s(now) if self.o["phase_reference"] == "fleet" else 0.0
        ahead = self.slot_ahead(now)     # shared circle: against the slot each keeps (phase.reslot)
        if ahead and ref is not None and self.o["phase_reference"] == "fleet":
            ref = statistics.median(ahead.values())
        self.slot_ref = ref                 # the holders' reference, against the slots they keep
        for a in fresh:
            if a.name not in now:
                continue                   # sent home since it was sampled (control.relief_fleet)
            s, sc = self.st[a.name], self.speeds[a.name]
            if ref is None or not self.fleet_ref.settled(a.name, now[a.name]):
                want = a.airspeed_mps      # no reference yet, or still joining
            else:
                err = ahead.get(a.name)
                if err is None and s.ahead_s is not None:
                    # a relief beside the one it relieves: onto that one's slot, as re-spaced
                    p = self.reliefs.relieves.get(a.name) if self.reliefs else None
                    err = s.ahead_s + (self.shift_of(p) if p else self.shift_of(a.name))
                want = phase_speed_mps(a, err - ref, horizon_s, self.o["deadband_s"])
            v = sc.next_mps(want, now[a.name])
            if v is None:
                continue
            s.speed_cmd_mps = v
            report.speed_commands.append((now[a.name], a.name, v))

            def send(name=a.name, v=v):
                try:
                    change_speed(self.clients[name], v)
                    self.speeds[name].done(v, True)
                except ConvoyMavError:
                    self.speeds[name].done(v, False)   # lost on the link: the next sample asks again
                    self.st[name].speed_failures += 1
            th = threading.Thread(target=send, daemon=True, name=f"speed {a.name}")
            th.start()
            self.threads.append(th)

    def status_line(self) -> str:
        spacing = []
        # neighbours still flying: a lost aircraft's last position says nothing
        holding = set(self.holders())
        order = sorted((a for a in self.ft.aircraft if a.first_entry_s is not None and not self.st[a.name].error
                        and a.name in holding), key=lambda a: a.first_entry_s)
        for a, b in zip(order, order[1:]):
            sa, sb = self.st[a.name].ahead_s, self.st[b.name].ahead_s
            if sa is not None and sb is not None:
                spacing.append(f"{a.name}>{b.name} {b.first_entry_s - a.first_entry_s + sa - sb:.1f}s")
        return format_status(self.since_t0(self.ft.aircraft[0].name), self.statuses, spacing)

    def finish(self, keep_phase: bool, timeouts: Timeouts) -> None:
        for th in self.threads:
            th.join(timeout=5.0 if not th.name.startswith("correct") else 30.0)
        if keep_phase:      # leave them at their planned airspeed, not a correction
            for a in self.ft.aircraft:
                sc = self.speeds[a.name]
                if self.st[a.name].retired_s is not None:
                    continue            # sent home at its planned airspeed already
                if sc.changed and sc.sent_mps != a.airspeed_mps or sc.failures:
                    try:        # the last word: retried as long as a mission item would be
                        change_speed(self.clients[a.name], a.airspeed_mps, retries=timeouts.retries)
                    except ConvoyMavError:
                        pass


def _check_args(pm: PlanMissions, start_mode: str, keep_phase: bool, phase_reference: str,
                delays_s: dict[str, float], correct_circle: bool | None) -> bool:
    """Refuse contradictory options before anything is sent; returns correct_circle resolved."""
    if phase_reference not in ("fleet", "plan"):
        raise LinkError(f"phase_reference {phase_reference!r}: expected 'fleet' or 'plan'")
    if start_mode not in START_MODES:
        raise LinkError(f"--start {start_mode!r}: expected one of {', '.join(START_MODES)}")
    if start_mode == "common" and keep_phase:
        raise LinkError("--start common steers nothing after T0; it cannot be combined with --keep-phase")
    if start_mode == "common" and correct_circle:
        raise LinkError("--start common corrects nothing after T0; it cannot be combined with circle correction")
    if start_mode == "common" and (pm.plan.get("missions") or {}).get("timing", "mission") != "mission":
        raise LinkError("--start common flies the missions' own timing; this plan releases its aircraft "
                        "from the ground (plan --timing release): use the scheduled start")
    unknown = sorted(set(delays_s) - {a.name for a in pm.aircraft})
    if unknown:
        raise LinkError(f"--delay {unknown[0]}: not an aircraft of the plan")
    if start_mode == "common" and any(delays_s.values()):
        raise LinkError("--start common starts every aircraft at one instant; a late start needs the "
                        "scheduled start")
    return start_mode == "scheduled" if correct_circle is None else correct_circle


def phase_deadband_s(plan: dict) -> float:
    """Timing error phase keeping leaves alone: a quarter of the plan's handoff slack, at most
    0.3 s (so a plan with 0.15 s of slack is held to about 0.04 s), at least 0.03 s (telemetry
    timing noise)."""
    slack = plan.get("handoff_slack_s")
    if slack is None or not math.isfinite(float(slack)) or float(slack) <= 0:
        return 0.3
    return min(0.3, max(0.03, 0.25 * float(slack)))


def start_fleet(plan_dir: str | Path, connections: list[str], *, sysid_map: dict[str, int] | None = None,
                signing_key: bytes | None = None, duration_s: float | None = None,
                keep_phase: bool = False, time_scale: float | None = None,
                horizon_s: float | None = None, deadband_s: float | None = None, on_circle_tol: float = 0.25,
                phase_reference: str = "fleet", arm_timeout_s: float = 10.0,
                settle_s: float | None = None, stale_s: float | None = None,
                speed_step_mps: float = 1.0, speed_interval_s: float = 1.0,
                delays_s: dict[str, float] | None = None, status_period_s: float = 1.0,
                position_rate_hz: float = 20.0, out=None, stop: threading.Event | None = None,
                discover_timeout_s: float = 5.0, timeouts: Timeouts = Timeouts(),
                on_message: Callable | None = None, start_mode: str = "scheduled",
                correct_circle: bool | None = None, tolerance: Tolerance = Tolerance(),
                max_corrections: int = 4, release_by: str | None = None,
                lost_after_s: float | None = None, battery_reserve_pct: float = 25.0) -> StartReport:
    """Start each aircraft at its scheduled offset, measure and correct its circle, and monitor
    (and with keep_phase, keep) its phase; return what was measured.

    start_mode: "scheduled" (default) starts each aircraft at its offset from plan.json;
    "common" arms every aircraft normally, then switches all to their missions at one instant
    (T0) and steers nothing afterwards: how an operator without this tool would fly the missions,
    so the missions' own timing is judged alone (keep_phase and correct_circle must be off;
    needs mission timing).
    correct_circle: rewrite a loiter flown off the plan beyond `tolerance` (module docstring);
    None = on for the scheduled start, off for the common one.
    duration_s: monitoring length in VEHICLE seconds after T0 (None: until Ctrl-C or `stop`).
    delays_s: extra start delay (vehicle s) per aircraft name (e.g. to rehearse a late starter).
    phase_reference: "fleet" (default) keeps each aircraft's timing error relative to the fleet's
    median, i.e. the entry spacing; "plan" holds each to the plan's absolute clock.
    on_circle_tol: the flown circle's centre is within this fraction of its radius of the loiter's.
    settle_s / stale_s: an aircraft counts in the fleet reference, and is corrected, once it has
    been on its circle this long (vehicle s; default a quarter lap), with a position sample no
    older than stale_s (default an eighth of a lap); see FleetReference.
    speed_step_mps / speed_interval_s: rate limit of speed commands (see SpeedCommander).
    on_message(msg): called with every message received (e.g. a telemetry recorder).
    release_by: release timing's holds are released "position" (default: as each aircraft passes
    its exit point on the lap that makes its slot, its hold airspeed phasing it onto that beat;
    control.release) or "clock" (at release_s on its own clock, wherever it is on the hold).
    Ctrl-C ends monitoring and leaves the aircraft flying their missions (loitering on their
    circles); if keep-phase changed an airspeed, the planned airspeed is restored.
    """
    out = out if out is not None else sys.stdout
    pm = load_plan_missions(plan_dir)
    delays_s = delays_s or {}
    correct = _check_args(pm, start_mode, keep_phase, phase_reference, delays_s, correct_circle)
    if release_by is None:
        # a plan with a crew brief is released by position; one written before it, on the clock
        # it was timed for (a recorded SITL flight, flown again as it was)
        release_by = "position" if pm.plan.get("crew") else "clock"
    if release_by not in ("position", "clock"):
        raise LinkError(f"release_by {release_by!r}; expected 'position' or 'clock'")
    if deadband_s is None:
        deadband_s = phase_deadband_s(pm.plan)
    opts = {"time_scale": time_scale, "lap_s": None, "settle_s": settle_s, "stale_s": stale_s,
            "speed_interval_s": speed_interval_s, "speed_step_mps": speed_step_mps, "tolerance": tolerance,
            "max_corrections": max_corrections, "on_circle_tol": on_circle_tol, "deadband_s": deadband_s,
            "phase_reference": phase_reference, "out": out, "release_by": release_by,
            "lost_after_s": lost_after_s, "battery_reserve_pct": battery_reserve_pct}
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
            raise PrecheckError("nothing was sent", reasons=problems)
        problems = _stand_problems(pm.plan, ft, found)
        if problems:
            raise PrecheckError("nothing was sent", reasons=problems)
        ses = _Session(gs, pm, found, ft, opts)
        report = StartReport(ses.statuses, ft.lap_s, {a.name: a.first_entry_s for a in ft.aircraft},
                             start_mode=start_mode, keep_phase=keep_phase, correct_circle=correct,
                             tolerance=tolerance, release_by=release_by)
        ses.wait_clocks(position_rate_hz, timeouts, discover_timeout_s)
        ses.start(start_mode, arm_timeout_s)
        with _ctrl_c_sets(stop or threading.Event(), report) as ev:
            _monitor(ses, report, ev, duration_s=duration_s, keep_phase=keep_phase,
                     correct=correct, start_mode=start_mode, delays_s=delays_s, arm_timeout_s=arm_timeout_s,
                     horizon_s=horizon_s if horizon_s is not None else ft.lap_s, status_period_s=status_period_s,
                     timeouts=timeouts, out=out)
    return report


def _launch_times(ses: _Session, delays_s: dict, out) -> dict[str, float]:
    """When start takes off each aircraft (own clock since T0): its planned start, and a delayed
    one when the runway is free (control.runway), said on a line of its own."""
    from convoy_mav.control.runway import RUNWAY_GAP_FRACTION, runway_times

    planned = {a.name: a.start_s for a in ses.ft.aircraft}
    interval = float((ses.pm.plan.get("crew") or {}).get("interval_s") or 0.0)
    times = runway_times(planned, delays_s, interval)
    for name, t in times.items():
        want = planned[name] + max(0.0, delays_s.get(name, 0.0))
        if t > want + 1e-6:
            print(f"{name}: {delays_s[name]:g} s late; takes off at +{t:.1f} s, when the runway is free "
                  f"({RUNWAY_GAP_FRACTION * interval:g} s from every other take-off), not at +{want:.1f} s",
                  file=out, flush=True)
    return times


def _stand_problems(plan_doc: dict, ft, found) -> list[str]:
    """Aircraft on the ground that do not stand where the plan's crew brief launches them, or face
    another heading (link.launch_check); airborne ones are not judged."""
    from convoy_mav.link.launch_check import read_stands, stand_problems

    ground = {a.name: (found[a.sysid][0], a.sysid, found[a.sysid][1].compid) for a in ft.aircraft
              if not found[a.sysid][1].armed and plan_doc.get("crew")}
    if not ground:
        return []
    stands = read_stands(ground)
    return [p for n, (lk, sid, _c) in ground.items()
            for p in stand_problems(plan_doc, n, sid, home=stands[n][0], heading_deg=stands[n][1])]


@contextlib.contextmanager
def _ctrl_c_sets(ev: threading.Event, report: "StartReport"):
    """While monitoring in the main thread, Ctrl-C (SIGINT) sets `ev` and marks the report
    interrupted instead of raising KeyboardInterrupt: a KeyboardInterrupt that lands inside a
    finaliser or a library's `except BaseException` is lost (the CI machine showed one: monitoring
    went on for 60 s after the signal), a flag is not. Elsewhere (another thread) nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield ev
        return

    def on_sigint(_signum, _frame):
        report.interrupted = True
        ev.set()
    old = signal.signal(signal.SIGINT, on_sigint)
    try:
        yield ev
    finally:
        signal.signal(signal.SIGINT, old)


def _respace(ses: _Session, report: StartReport, missing: set[str], out, tty: bool) -> None:
    """The slots still flown spaced evenly again (or the plan's once the fleet is whole): said,
    then steered to by phase keeping; nothing is sent to an aircraft that is not flying."""
    flying = [n for n in ses.holders() if n not in missing]
    unseen = [n for n, why in ses.lost_why.items() if why.startswith("no position")]
    shifts = ses.respace(flying, unseen)
    if shifts is None:
        return
    lap = ses.tracks[flying[0]].lap_s
    if isinstance(shifts, str):
        line = shifts
    else:
        report.respaced.append((ses.since_t0(flying[0]), sorted(flying), dict(shifts)))
        moves = ", ".join(f"{n} {v:+.1f} s" for n, v in sorted(shifts.items()) if abs(v) >= 0.05)
        line = (f"re-spacing the {len(flying)} still flying to {lap / len(flying):.1f} s apart by airspeed "
                f"({moves or 'no moves'}); the convoy gets the paper's best for {len(flying)} once they are there"
                if shifts else f"the fleet is whole again: back to the plan's slots, {lap / len(flying):.1f} s apart")
    print(("\r\033[K" if tty else "") + line, file=out, flush=True)


def _monitor(ses: _Session, report: StartReport, stop: threading.Event, *, duration_s, keep_phase: bool,
             correct: bool, start_mode: str, delays_s: dict, arm_timeout_s: float, horizon_s: float,
             status_period_s: float, timeouts: Timeouts, out) -> None:
    """The loop after T0: start and release on schedule, measure, correct, keep phase, print."""
    ft, st = ses.ft, ses.st
    to_start = {} if start_mode in ("common", "crew") else _launch_times(ses, delays_s, out)
    crew = start_mode == "crew"
    to_release = {a.name: a.release_s + delays_s.get(a.name, 0.0) for a in ft.aircraft
                  if a.release_s is not None and a.release_seq is not None}
    holds = ses.hold_releases() if ses.o.get("release_by", "position") == "position" else {}
    for name in holds:
        to_release.pop(name, None)           # released by position instead of on the clock
    tty = hasattr(out, "isatty") and out.isatty()
    last_print = -1e9
    reported: set[str] = set()
    missing: set[str] = set()          # not flying its slot: never launched, or refused
    last_look = -1e9
    try:
        while not stop.is_set():
            # a vehicle that refused: its reason once, on its own line, and no more attempts for it
            for s in ses.statuses:
                if s.error and s.name not in reported:
                    reported.add(s.name)
                    print(("\r\033[K" if tty else "") + f"{s.name} (sysid {s.sysid}): {s.error}", file=out, flush=True)
                    to_release.pop(s.name, None)
            if reported and len(reported) == len(ses.statuses):
                break                   # every aircraft refused: nothing left to monitor
            if crew:
                for s in ses.statuses:
                    if not s.started and ses.crew_launched(s.name):
                        s.started = True
                        if s.name in missing:
                            missing.discard(s.name)
                            print(("\r\033[K" if tty else "") + f"{s.name}: took off at "
                                  f"+{ses.since_t0(s.name):.0f} s; it is released by position into its slot",
                                  file=out, flush=True)
                            if keep_phase and ses.shift_s:
                                _respace(ses, report, missing, out, tty)
            # who is lost or missing: looked at 4 times a wall second, not every 20 ms pass
            look = time.monotonic() - last_look >= 0.25
            if look:
                last_look = time.monotonic()
            retired = ses.reliefs.retired() if ses.reliefs else set()
            lost = ses.lost(missing | retired) if look else {}
            if lost:
                ses.lost_why.update(lost)
                for name, why in lost.items():
                    st[name].error = f"lost: {why}"      # no more phase keeping or releases for it
                    reported.add(name)
                report.lost += [(ses.since_t0(n), n, why) for n, why in lost.items()]
                for n in lost if ses.reliefs else ():
                    ses.reliefs.launch_spare(n, to_start, holds, crew, out, tty)
            newly = (ses.not_flying(crew, missing | retired) | set(lost)) if look else set()
            if newly:
                missing |= newly
                ses.missing = set(missing)
                report.missing.append((min(ses.since_t0(n) for n in newly), sorted(missing)))
                print(("\r\033[K" if tty else "") + ses.missing_line(newly, missing, crew), file=out, flush=True)
                if keep_phase:
                    _respace(ses, report, missing, out, tty)
            for name in list(to_start):
                if ses.since_t0(name) >= to_start[name]:
                    del to_start[name]
                    a = ses.by_name[name]
                    ses.spawn(name, lambda a=a: start_one(ses.clients[a.name], ses.info(a.name), a, arm_timeout_s),
                              "started")
            for name in list(to_release):
                if st[name].started and ses.since_t0(name) >= to_release[name]:
                    del to_release[name]
                    ses.spawn(name, lambda n=name: ses.clients[n].set_current(ses.by_name[n].release_seq), "released")
            for name in [n for n, hr in holds.items() if st[n].started and not st[n].error and not hr.released]:
                ses.hold_step(name, holds[name])
            fresh = [a for a in ft.aircraft if st[a.name].started and not st[a.name].error
                     and st[a.name].retired_s is None and ses.sample(a, report, correct)]
            ses.retime(report)
            if keep_phase and fresh:
                ses.keep_phase(fresh, report, horizon_s)
            if ses.reliefs:
                now = {a.name: ses.since_t0(a.name) for a in ft.aircraft
                       if st[a.name].started and not st[a.name].error}
                ref = getattr(ses, "slot_ref", None)
                if ref is None:
                    holding = set(ses.holders())
                    ref = ses.fleet_ref.reference_s({n: t for n, t in now.items() if n in holding})
                ses.reliefs.step(now, ref, missing, out, tty)
                if ses.reliefs.whole_again:
                    ses.reliefs.whole_again = False
                    if keep_phase:
                        _respace(ses, report, missing, out, tty)
            if time.monotonic() - last_print >= status_period_s:
                last_print = time.monotonic()
                line = ses.status_line()
                print(("\r" + line + "\033[K") if tty else line, file=out, end="" if tty else "\n", flush=True)
            if duration_s is not None and not to_start and not to_release \
                    and all(hr.released or st[n].error or n in missing for n, hr in holds.items()) \
                    and min(ses.since_t0(a.name) for a in ft.aircraft) >= duration_s:
                # a relief still on its way onto its slot: the watch goes on until the relieved one
                # is sent home (at most RELIEF_GRACE_LAPS laps more), not with two on one slot
                # (and a lap after the last swap: the relief is seen keeping the slot alone)
                t_min = min(ses.since_t0(a.name) for a in ft.aircraft)
                if not (ses.reliefs and (ses.reliefs.open_swaps(missing) or t_min < ses.reliefs.last_leave_s() + ft.lap_s)
                        and t_min < duration_s + RELIEF_GRACE_LAPS * ft.lap_s):
                    break
            # sleep to the next scheduled action if it is sooner (at 20x, 20 ms is 0.4 s)
            due = [(to_start[n] - ses.since_t0(n)) / ses.clocks[n].rate for n in to_start]
            due += [(to_release[n] - ses.since_t0(n)) / ses.clocks[n].rate for n in to_release if st[n].started]
            time.sleep(max(0.0, min([0.02, *due])))
    except KeyboardInterrupt:
        report.interrupted = True
    finally:
        ses.finish(keep_phase, timeouts)
        ses.retimed_entries(report)
        if ses.reliefs:
            report.swaps = sorted(ses.reliefs.swaps.values(), key=lambda w: w.planned_on_slot_s or 0.0)
        line = ses.status_line()           # the final state, after any correction messages
        print(("\r" + line + "\033[K\n") if tty else line, file=out, flush=True)
        if report.interrupted:
            print("monitoring stopped; the aircraft keep flying their missions (loitering on "
                  "their circles)", file=out)
