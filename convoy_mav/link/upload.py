"""Fleet upload: pre-checks, backups, parallel verified uploads, restore on failure.

Builders compute, runners act: `load_plan_missions` and `resolve_mapping` are pure-ish readers;
`upload_fleet` owns the sockets (through a backend context manager) and the threads.

Per vehicle, in its own thread:
  1. download the current mission and save it as `backups/<name>-sysid<N>-<UTC>.waypoints`
     (atomically) in the plan directory;
  2. if it already holds the new mission: verified, nothing written (running again is safe);
  3. upload, download, compare item by item; up to `attempts` times;
  4. if still not verified: put the backup back (ArduPilot writes non-atomically, so an
     interrupted upload leaves a mix of old and new), verify that, and report what it holds.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path

from convoy_mav.errors import ConvoyMavError, FormatError, LinkError
from convoy_mav.fileio import atomic_write_text
from convoy_mav.formats.plan_dir import read_plan_dir
from convoy_mav.formats import waypoints
from convoy_mav.geo import distance_m
from convoy_mav.link.backends import open_backend
from convoy_mav.link.connection import AUTOPILOT_NAMES, DIALECT_AUTOPILOT
from convoy_mav.link.errors import MissionAckError, PrecheckError
from convoy_mav.link.protocol import Timeouts, same_mission
from convoy_mav.missions.items import MissionItem

# ACK codes that say the vehicle will never take this mission: retrying the same items is useless
_DEFINITE_REFUSALS = {2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12}
NO_SPACE = 4
HOME_FIRST_TRY_S = 2.0           # seconds without a home (asked at 4 Hz) before a status line says we wait
HOME_RETRY_S = 2.0               # seconds between asks once the first 3 s of asking are over
# ArduPlane answers MISSION_COUNT with NO_SPACE for a moment after power-on (its mission storage
# is not ready yet): a NO_SPACE from a vehicle up for less than this (its own seconds since
# boot, time_boot_ms) is retried for up to `boot_wait_s`, not taken as "mission too big"
JUST_BOOTED_S = 60.0
NO_SPACE_RETRY_S = 0.5


@dataclass(frozen=True)
class AircraftMission:
    """What goes to one aircraft."""

    name: str
    sysid: int | None
    autopilot: str                   # "ardupilot" | "px4"
    items: tuple[MissionItem, ...]


@dataclass(frozen=True)
class PlanMissions:
    plan_dir: Path
    plan: dict
    aircraft: tuple[AircraftMission, ...]

    @property
    def launch(self) -> tuple[float, float] | None:
        lat, lon = self.plan.get("launch_lat_deg"), self.plan.get("launch_lon_deg")
        return (float(lat), float(lon)) if lat is not None and lon is not None else None




def load_plan_missions(plan_dir: str | Path) -> PlanMissions:
    """plan.json + each aircraft's `.waypoints`, checked for what upload needs."""
    plan_dir = Path(plan_dir)
    if not plan_dir.is_dir():
        raise LinkError(f"{plan_dir}: not a directory; expected the output of `convoy-mav plan --out`")
    plan, missions = read_plan_dir(plan_dir)
    out = []
    for i, ac in enumerate(plan.get("aircraft", [])):
        name = ac.get("name")
        if not name:
            raise LinkError(f"{plan_dir / 'plan.json'}: aircraft[{i}].name missing")
        ap = ac.get("autopilot")
        if ap not in DIALECT_AUTOPILOT:
            raise LinkError(f"{plan_dir / 'plan.json'}: aircraft[{i}].autopilot is {ap!r}; "
                            f"expected 'ardupilot' or 'px4'")
        if name not in missions:
            raise LinkError(f"{plan_dir}: no mission file for aircraft {name!r}")
        sysid = ac.get("sysid")
        out.append(AircraftMission(name, int(sysid) if sysid is not None else None, ap,
                                   tuple(missions[name])))
    if not out:
        raise LinkError(f"{plan_dir / 'plan.json'}: aircraft list is empty")
    return PlanMissions(plan_dir, plan, tuple(out))


def parse_map(text: str | None) -> dict[str, int]:
    """`--map uav1=3,uav2=4` -> {"uav1": 3, "uav2": 4}."""
    if not text:
        return {}
    out: dict[str, int] = {}
    for part in text.split(","):
        name, eq, sid = part.strip().partition("=")
        if not eq or not name or not sid.strip().isdigit() or not 1 <= int(sid) <= 254:
            raise LinkError(f"--map {part.strip()!r}: expected NAME=SYSID with SYSID 1..254")
        out[name.strip()] = int(sid)
    return out


def parse_only(text: str | None, pm: PlanMissions) -> tuple[str, ...] | None:
    """`--only uav3,uav5` -> ("uav3", "uav5") in plan order; None selects every aircraft."""
    if text is None:
        return None
    names = [n.strip() for n in text.split(",")]
    known = [a.name for a in pm.aircraft]
    if not all(names):
        raise LinkError(f"--only {text!r}: expected NAME[,NAME...] (aircraft: {', '.join(known)})")
    unknown = [n for n in names if n not in known]
    if unknown:
        raise LinkError(f"--only {', '.join(unknown)}: not in the plan (aircraft: {', '.join(known)})")
    return tuple(n for n in known if n in names)


def select_aircraft(pm: PlanMissions, only: Iterable[str] | None) -> PlanMissions:
    """The plan restricted to `only` (names, checked against the plan); all of it for None."""
    if only is None:
        return pm
    only = set(only)
    known = {a.name for a in pm.aircraft}
    unknown = sorted(only - known)
    if unknown or not only:
        raise LinkError(f"--only {', '.join(unknown) or '(empty)'}: not in the plan "
                        f"(aircraft: {', '.join(a.name for a in pm.aircraft)})")
    return PlanMissions(pm.plan_dir, pm.plan, tuple(a for a in pm.aircraft if a.name in only))


def resolve_mapping(pm: PlanMissions, overrides: dict[str, int],
                    discovered: Iterable[int] | None = None) -> dict[str, int]:
    """aircraft name -> sysid: `--map` overrides, then plan.json, then (if every aircraft lacks
    one) the discovered sysids in ascending order matched to aircraft in plan order."""
    names = [a.name for a in pm.aircraft]
    unknown = sorted(set(overrides) - set(names))
    if unknown:
        raise PrecheckError(f"--map names {', '.join(unknown)}: not in the plan (aircraft: {', '.join(names)})")
    mapping = {a.name: overrides.get(a.name, a.sysid) for a in pm.aircraft}
    if all(v is None for v in mapping.values()) and discovered is not None:
        found = sorted(discovered)
        if len(found) != len(names):
            raise PrecheckError(f"system-id mapping: plan has no sysids and {len(found)} vehicles were heard "
                                f"({', '.join(map(str, found)) or 'none'}) for {len(names)} aircraft; "
                                f"give --map NAME=SYSID,...")
        mapping = dict(zip(names, found))
    missing = [n for n, v in mapping.items() if v is None]
    if missing:
        raise PrecheckError(f"system-id mapping incomplete: no sysid for {', '.join(missing)}; "
                            f"give --map NAME=SYSID,...")
    by_sysid: dict[int, list[str]] = {}
    for n, v in mapping.items():
        by_sysid.setdefault(v, []).append(n)
    dup = {s: ns for s, ns in by_sysid.items() if len(ns) > 1}
    if dup:
        s, ns = next(iter(dup.items()))
        raise PrecheckError(f"system-id mapping: sysid {s} given to {', '.join(ns)}; each aircraft needs its own")
    return mapping  # type: ignore[return-value]


@dataclass
class VehicleOutcome:
    name: str
    sysid: int | None
    status: str = "pending"          # verified | failed | would-send | skipped (not in --only)
    reason: str = ""
    holds: str = ""
    backup: Path | None = None
    attempts: int = 0
    elapsed_s: float = 0.0
    datagrams: int = 0               # mission-protocol datagrams sent to it (backup, upload, verify)


@dataclass
class FleetUploadReport:
    outcomes: list[VehicleOutcome] = field(default_factory=list)
    dry_run: bool = False

    @property
    def ok(self) -> bool:
        return all(o.status in ("verified", "would-send", "skipped") for o in self.outcomes)

    def table(self) -> str:
        rows = [("aircraft", "sysid", "result", "attempts", "time_s", "detail")]
        for o in self.outcomes:
            detail = o.reason if o.status != "verified" else o.holds
            if o.status == "failed":
                detail = f"{o.reason}; now holds {o.holds}"
            rows.append((o.name, "-" if o.sysid is None else str(o.sysid), o.status, str(o.attempts), f"{o.elapsed_s:.2f}", detail))
        w = [max(len(r[i]) for r in rows) for i in range(5)]
        return "\n".join("  ".join(c.ljust(w[i]) for i, c in enumerate(r[:5])) + "  " + r[5] for r in rows)


def _now_tag() -> str:
    return datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S.%fZ")


class _Bars:
    """One tqdm bar per vehicle, quiet when output is not a terminal."""

    def __init__(self, names: list[str], enabled: bool):
        self.bars = {}
        if enabled:
            from tqdm import tqdm
            for i, n in enumerate(names):
                self.bars[n] = tqdm(total=1, desc=f"{n:>8}", position=i, leave=True, unit="item",
                                    bar_format="{desc} {bar} {n_fmt}/{total_fmt} {postfix}")

    def update(self, name: str, phase: str, done: int, total: int) -> None:
        bar = self.bars.get(name)
        if bar is None:
            return
        bar.total = max(total, 1)
        bar.n = done
        bar.set_postfix_str(phase, refresh=False)
        bar.refresh()

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()


def _gps_note(v) -> str:
    """Why a vehicle may have no home yet, as far as its GPS_RAW_INT tells."""
    fix = v.gps_fix_type() if hasattr(v, "gps_fix_type") else None
    if fix is None:
        return "no HOME_POSITION answer yet"
    if fix < 3:
        return "no GPS fix yet"
    return "GPS has a fix; home not set yet"


def _wait_homes(pm: PlanMissions, mapping: dict[str, int], vehicles: dict, timeout_s: float,
                out) -> dict[str, tuple[float, float, float] | None]:
    """Each vehicle's home, through the one readiness wait (link.ready.wait_ready, need "home"),
    all vehicles at once; a vehicle that has none yet (just powered on, no GPS fix) is waited for
    up to `timeout_s` seconds, with one status line when the wait starts (after HOME_FIRST_TRY_S
    without one) and one when its home arrives."""
    from convoy_mav.link.ready import wait_ready

    waited: dict[str, str] = {}

    def status(name: str, s, elapsed_s: float) -> str | None:
        if s.home:
            return f"{name}: home position received after {elapsed_s:.1f} s" if name in waited else None
        if timeout_s <= 0 or (elapsed_s < HOME_FIRST_TRY_S and name not in waited):
            return None
        if name not in waited:
            waited[name] = (f"{name}: waiting for a home position ({s.gps_note()}); up to {timeout_s:g} s "
                            f"(--home-timeout)")
        return waited[name]

    probes = {ac.name: vehicles[mapping[ac.name]] for ac in pm.aircraft}
    # at least 3 s in all: on a lossy link each request is a coin toss (20 % loss each way:
    # 0.64), so fewer tries failed about 1 run in 20
    states = wait_ready(probes, need="home", timeout_s=max(timeout_s, 3.0), out=out, status=status,
                        raise_on_timeout=False, request_period_s=HOME_RETRY_S)
    return {name: (probes[name].home() if s.home else None) for name, s in states.items()}


class _ParamReads:
    """Every ArduPlane's loiter parameters read at once, one thread per vehicle, while the home
    wait goes on; result() waits for them and raises the first PrecheckError in plan order."""

    def __init__(self, pm: PlanMissions, mapping: dict[str, int], vehicles: dict):
        from convoy_mav.link.vehicle_params import ARDUPILOT_PARAMS, OPTIONAL_PARAMS

        self.values: dict[str, dict | BaseException] = {}
        self.threads = []
        for ac in pm.aircraft:
            v = vehicles[mapping[ac.name]]
            if ac.autopilot != "ardupilot" or not hasattr(v, "params"):
                continue

            def read(name=ac.name, v=v):
                try:
                    self.values[name] = v.params(ARDUPILOT_PARAMS, OPTIONAL_PARAMS)
                except BaseException as exc:      # handed to the caller's thread in result()
                    self.values[name] = exc

            t = threading.Thread(target=read, name=f"upload params {ac.name}", daemon=True)
            self.threads.append(t)
            t.start()

    def result(self) -> dict[str, dict]:
        for t in self.threads:
            t.join()
        for v in self.values.values():
            if isinstance(v, BaseException):
                raise v
        return self.values


def _param_problems(pm: PlanMissions, mapping: dict[str, int], vehicles: dict, homes: dict,
                    params: dict[str, dict] | None = None) -> list[str]:
    """What the plan assumed about how each ArduPlane flies a loiter (NAVL1_LIM_BANK, NAVL1_PERIOD,
    field elevation, SITL) that the vehicle contradicts (link.vehicle_params). `params`: what
    _ParamReads read (read now if not given)."""
    from convoy_mav.link.vehicle_params import OFFER, facts_from, mismatches

    if params is None:
        params = _ParamReads(pm, mapping, vehicles).result()
    problems = []
    for ac in pm.aircraft:
        if ac.name not in params:
            continue
        v = vehicles[mapping[ac.name]]
        home = homes.get(ac.name)
        facts = facts_from(ac.name, v.sysid, ac.autopilot, params[ac.name], home[2] if home else None)
        problems += [f"{ac.name} (sysid {v.sysid}): {m}" for m in mismatches(pm.plan, facts)]
    if problems:
        problems[-1] += f" ({OFFER})"
    return problems


def _precheck(pm: PlanMissions, mapping: dict[str, int], vehicles: dict, home_max_distance_m: float,
              home_timeout_s: float = 0.0, out=None, check_params: bool = True,
              in_flight: bool = False) -> list[str]:
    """Every reason not to write anything (all vehicles checked, not just the first)."""
    problems = []
    launch = pm.launch
    check_home = []
    for ac in pm.aircraft:
        v = vehicles[mapping[ac.name]]
        want = DIALECT_AUTOPILOT[ac.autopilot]
        if v.autopilot != want:
            problems.append(f"{ac.name} (sysid {v.sysid}): HEARTBEAT autopilot is "
                            f"{AUTOPILOT_NAMES.get(v.autopilot, v.autopilot)} ({v.autopilot}), the mission is "
                            f"written for {ac.autopilot} ({want})")
            continue
        if not in_flight and v.armed():
            # the plan files mark the take-off current: PX4 flies an uploaded mission from its
            # current item at once, so an airborne PX4 would turn back to its take-off
            problems.append(f"{ac.name} (sysid {v.sysid}): armed; a mission written now replaces the one "
                            f"it is flying (a PX4 starts again at the take-off the plan marks current): "
                            f"land and disarm it first, or give --in-flight to write it with no item "
                            f"marked current (the autopilot keeps its current item number)")
            continue
        if launch is not None and home_max_distance_m > 0:
            check_home.append(ac)
    # the parameters are read while the homes are waited for: both at once, every vehicle at once
    reads = _ParamReads(pm, mapping, vehicles) if check_params and not problems else None
    homes = {}
    if check_home:
        homes = _wait_homes(PlanMissions(pm.plan_dir, pm.plan, tuple(check_home)), mapping, vehicles,
                            home_timeout_s, out if out is not None else sys.stdout)
    if reads is not None:
        problems += _param_problems(pm, mapping, vehicles, homes, reads.result())
    if not check_home:
        return problems
    for ac in check_home:
        v = vehicles[mapping[ac.name]]
        home = homes.get(ac.name)
        if home is None:
            problems.append(f"{ac.name} (sysid {v.sysid}): no HOME_POSITION within {max(home_timeout_s, 3.0):g} s "
                            f"({_gps_note(v)}; requested with MAV_CMD_REQUEST_MESSAGE 242 and "
                            f"MAV_CMD_GET_HOME_POSITION); cannot check its home against the plan's launch "
                            f"point (--home-timeout waits longer, --max-home-distance 0 skips it)")
            continue
        if pm.plan.get("crew") and not in_flight:
            # the crew brief: where it stands and the heading it faces (link.launch_check)
            from convoy_mav.link.launch_check import stand_problems

            hdg = v.heading_deg() if hasattr(v, "heading_deg") else None
            problems += stand_problems(pm.plan, ac.name, v.sysid, home=(home[0], home[1]), heading_deg=hdg)
            continue
        d = distance_m(home[0], home[1], launch[0], launch[1])
        if d > home_max_distance_m:
            problems.append(f"{ac.name} (sysid {v.sysid}): home {home[0]:.6f},{home[1]:.6f} is "
                            f"{d:.0f} m from the plan's launch {launch[0]:.6f},{launch[1]:.6f}; "
                            f"expected within {home_max_distance_m:g} m")
    return problems


def _describe(items: list[MissionItem] | tuple[MissionItem, ...]) -> str:
    return f"{len(items)} items"


def _holds(old: list[MissionItem], now: list[MissionItem], autopilot: str) -> bool:
    """The vehicle holds `old` (an empty ArduPilot mission still reads back its home slot)."""
    if not old:
        return len(now) <= (1 if autopilot == "ardupilot" else 0)
    return same_mission(old, now, autopilot) is None


def _just_booted(v) -> bool:
    """The vehicle powered on less than JUST_BOOTED_S of its own seconds ago (unknown: no)."""
    up = v.uptime_s() if hasattr(v, "uptime_s") else None
    return up is not None and up < JUST_BOOTED_S


def _run_vehicle(ac: AircraftMission, v, pm: PlanMissions, out: VehicleOutcome, attempts: int,
                 bar: Callable[[str, int, int], None], abort: threading.Event,
                 boot_wait_s: float = 0.0) -> None:
    sent0 = getattr(v, "sent", 0)
    try:
        write_and_verify(ac, v, pm, out, attempts, bar, abort, boot_wait_s)
    finally:
        out.datagrams = getattr(v, "sent", 0) - sent0


def write_and_verify(ac: AircraftMission, v, pm: PlanMissions, out: VehicleOutcome, attempts: int,
                       bar: Callable[[str, int, int], None], abort: threading.Event,
                       boot_wait_s: float) -> None:
    t0 = time.monotonic()
    items = list(ac.items)
    try:
        # 1. backup
        bar("backup", 0, 1)
        old = v.download(lambda d, n: bar("backup", d, n))
        path = pm.plan_dir / "backups" / f"{ac.name}-sysid{v.sysid}-{_now_tag()}.waypoints"
        atomic_write_text(path, waypoints.dumps(old))   # an empty mission is a header only
        out.backup = path
    except ConvoyMavError as exc:
        out.status, out.reason = "failed", f"could not read its current mission for a backup: {exc}"
        out.holds = "its previous mission (nothing was written)"
        out.elapsed_s = time.monotonic() - t0
        return
    check = getattr(v, "mission_check", None) if ac.autopilot == "px4" else None
    first_error = ""
    if same_mission(items, old, ac.autopilot) is None:
        refused = check(len(items), time.monotonic() - 2.0) if check else None
        if refused is None:
            out.status, out.holds = "verified", f"new mission ({_describe(items)}), already on board"
            out.elapsed_s = time.monotonic() - t0
            bar("verified", 1, 1)
            return
        # on board but refused by the vehicle: the same items again cannot succeed
        out.status, out.reason, out.attempts = "failed", refused, 0
        out.holds = f"the new mission ({_describe(items)}), which it refuses to fly"
        out.elapsed_s = time.monotonic() - t0
        bar("failed", 0, 1)
        return
    last_diff = None
    attempt = 0
    while attempt < attempts:
        if abort.is_set():
            first_error = first_error or "interrupted (Ctrl-C)"
            break
        attempt += 1
        out.attempts = attempt
        try:
            t_up = time.monotonic()
            v.upload(items, lambda d, n, a=attempt: bar(f"upload #{a}", d, n))
            got = v.download(lambda d, n: bar("verify", d, n))
            diff = same_mission(items, got, ac.autopilot)
            if diff is None:
                refused = check(len(items), t_up) if check else None
                if refused is not None:
                    first_error = refused        # the vehicle's own verdict: no retry helps
                    break
                out.status, out.holds = "verified", f"new mission ({_describe(items)})"
                out.elapsed_s = time.monotonic() - t0
                bar("verified", 1, 1)
                return
            first_error = first_error or f"verify: {diff}"
            if diff == last_diff:
                break                            # stored the same way twice: not the link
            last_diff = diff
        except MissionAckError as exc:
            if exc.code == NO_SPACE and _just_booted(v) and time.monotonic() - t0 < boot_wait_s:
                # ArduPlane right after power-on; not an attempt used up
                bar("vehicle booting: NO_SPACE, retrying", 0, len(items))
                time.sleep(NO_SPACE_RETRY_S)
                attempt -= 1
                continue
            first_error = first_error or str(exc)
            if exc.code in _DEFINITE_REFUSALS:
                break
        except ConvoyMavError as exc:
            first_error = first_error or str(exc)
    # 4. restore (as many tries as the upload had: the link may still be poor)
    out.status, out.reason = "failed", first_error
    bar("restoring", 0, 1)
    out.holds = f"UNKNOWN items; backup at {out.backup}"
    for attempt in range(attempts):
        try:
            now = v.download()
            if _holds(old, now, ac.autopilot):
                out.holds = (f"its previous mission ({_describe(old)}), "
                             + ("unchanged" if attempt == 0 else f"restored from {out.backup}"))
                break
            if old:
                v.upload(old, lambda d, n: bar("restoring", d, n))
            else:
                v.clear()
            if _holds(old, v.download(), ac.autopilot):
                out.holds = f"its previous mission ({_describe(old)}), restored from {out.backup}"
                break
        except ConvoyMavError as exc:
            out.holds = f"UNKNOWN items (restore failed: {exc}); backup at {out.backup}"
    out.elapsed_s = time.monotonic() - t0
    bar("failed", 0, 1)


def upload_fleet(plan_dir: str | Path, connections: list[str], *, backend: str = "pymavlink",
                 sysid_map: dict[str, int] | None = None, signing_key: bytes | None = None,
                 home_max_distance_m: float = 500.0, dry_run: bool = False, attempts: int = 3,
                 discover_timeout_s: float = 5.0, timeouts: Timeouts = Timeouts(),
                 progress: bool | None = None, out=None, only: Iterable[str] | None = None,
                 home_timeout_s: float = 0.0, check_params: bool = True,
                 in_flight: bool = False) -> FleetUploadReport:
    """Put each aircraft's mission on its vehicle, verified; see the module docstring.

    `only`: names of the aircraft to upload (the others are not contacted and need not be on
    line; they are reported as "skipped"). `home_timeout_s`: how long to wait for a vehicle
    that has no home yet (just powered on, no GPS fix), and for a NO_SPACE it answers right
    after boot to clear, in seconds.

    Raises PrecheckError (nothing written) if the mapping, dialect or home check fails, a vehicle
    is armed (unless `in_flight`: then every item goes with its current flag cleared, so that the
    autopilot keeps flying its current item number), or (with check_params) an ArduPlane's loiter
    parameters or field elevation are not what the plan assumed.
    Returns a report; `report.ok` is False if any vehicle failed (each says what it holds).
    """
    out = out if out is not None else sys.stdout
    full = load_plan_missions(plan_dir)
    pm = select_aircraft(full, only)
    if in_flight:
        pm = replace(pm, aircraft=tuple(replace(a, items=tuple(replace(it, current=0) for it in a.items))
                                        for a in pm.aircraft))
    overrides = sysid_map or {}
    if progress is None:
        progress = hasattr(out, "isatty") and out.isatty()
    report = FleetUploadReport(dry_run=dry_run)
    selected = {a.name for a in pm.aircraft}
    skipped = [VehicleOutcome(a.name, overrides.get(a.name, a.sysid), "skipped",
                              "not in --only; not contacted, its mission untouched")
               for a in full.aircraft if a.name not in selected]

    def rows(these: list[VehicleOutcome]) -> list[VehicleOutcome]:
        """In plan order, skipped aircraft included."""
        by = {o.name: o for o in these + skipped}
        return [by[a.name] for a in full.aircraft]

    if only is not None:
        # a sysid is needed per selected aircraft without hearing the whole fleet
        unknown = sorted(set(overrides) - {a.name for a in full.aircraft})
        if unknown:
            raise PrecheckError(f"--map names {', '.join(unknown)}: not in the plan "
                                f"(aircraft: {', '.join(a.name for a in full.aircraft)})")
        overrides = {k: v for k, v in overrides.items() if k in selected}
        no_sysid = [a.name for a in pm.aircraft if a.sysid is None and a.name not in overrides]
        if no_sysid:
            raise PrecheckError(f"--only: no sysid for {', '.join(no_sysid)} in plan.json; "
                                f"give --map NAME=SYSID,... for the aircraft selected")
    if dry_run and not connections:
        mapping = resolve_mapping(pm, overrides)
        mine = [VehicleOutcome(ac.name, mapping[ac.name], "would-send",
                               f"{_describe(ac.items)} ({ac.autopilot}), not connected")
                for ac in pm.aircraft]
        report.outcomes = rows(mine)
        return report
    with open_backend(backend, connections, signing_key=signing_key, timeouts=timeouts) as be:
        need_discovery = all(ac.sysid is None and ac.name not in overrides for ac in pm.aircraft)
        discovered = be.discover(timeout_s=min(discover_timeout_s, 3.0)) if need_discovery else None
        mapping = resolve_mapping(pm, overrides, discovered)
        vehicles = be.vehicles(mapping.values(), timeout_s=discover_timeout_s)
        problems = _precheck(pm, mapping, vehicles, home_max_distance_m, home_timeout_s, out,
                             check_params=check_params, in_flight=in_flight)
        if problems:
            raise PrecheckError("nothing was sent", reasons=problems)
        if dry_run:
            mine = []
            for ac in pm.aircraft:
                v = vehicles[mapping[ac.name]]
                mine.append(VehicleOutcome(ac.name, v.sysid, "would-send",
                                           f"{_describe(ac.items)} ({ac.autopilot}) via {v.where}"))
            report.outcomes = rows(mine)
            return report
        bars = _Bars([ac.name for ac in pm.aircraft], bool(progress))
        threads = []
        abort = threading.Event()
        try:
            for ac in pm.aircraft:
                v = vehicles[mapping[ac.name]]
                o = VehicleOutcome(ac.name, v.sysid)
                report.outcomes.append(o)
                t = threading.Thread(target=_run_vehicle, name=f"upload {ac.name}",
                                     args=(ac, v, pm, o, attempts,
                                           lambda ph, d, n, name=ac.name: bars.update(name, ph, d, n),
                                           abort, home_timeout_s),
                                     daemon=True)
                threads.append(t)
                t.start()
            try:
                for t in threads:
                    t.join()
            except KeyboardInterrupt:
                # stopping now could leave an ArduPilot holding half a mission: no new attempts,
                # but let each vehicle finish its transfer or get its backup back
                abort.set()
                print("interrupted: finishing the transfers in progress and restoring backups "
                      "(Ctrl-C again to abandon them)", file=sys.stderr)
                for t in threads:
                    t.join()
        finally:
            bars.close()
    report.outcomes = rows(report.outcomes)
    return report
