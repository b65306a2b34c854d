"""One fake vehicle on the wire: bytes in, bytes out, around a flight model (`Aircraft`).

A `Vehicle` owns its MAVLink 2 encoder/parser (system id `sysid`, component 1, optional
signing), the vehicle side of the mission protocol (protocol.py), command handling, the
parameter protocol, telemetry streams and its persistent state. It never touches a socket:
`receive(datagram, now_s)` and `poll(now_s)` return the datagrams to send, and
`advance(dt_s)` moves the flight forward. fleet.py connects vehicles to UDP ports.

Two clocks, on purpose:
- Flight runs on SIMULATED time, advanced by `advance(dt_s)` (the fleet scales wall time by
  its speed-up, or a test lock-steps it). `time_boot_ms` in telemetry is simulated time.
- Telemetry rates and protocol timers run on WALL time (`now_s`, monotonic seconds): a real
  autopilot streams GLOBAL_POSITION_INT at a few hertz whatever happens in the air, and a
  link at 100x speed-up could not carry 100x the stream rate; each message reports the
  current simulated state. Mission-protocol timeouts guard the link, so they stay real seconds.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from convoy_mav.errors import ConvoyMavError
from convoy_mav.fileio import atomic_write_text
from convoy_mav.sim import feasibility
from convoy_mav.sim.personality import Personality, personality as get_personality
from convoy_mav.sim.protocol import MISSION, MISSION_TYPES, MissionServer, WireItem, statustext

STATE_VERSION = 1
_SIGNING_EPOCH_UNIX_S = 1420070400      # MAVLink signing timestamps count from 2015-01-01

# Wall-clock stream intervals (s), close to ArduPlane SITL/MAVProxy defaults (SRx_* rates).
DEFAULT_INTERVALS_S = {
    "HEARTBEAT": 1.0, "SYS_STATUS": 1.0, "SYSTEM_TIME": 1.0, "GPS_RAW_INT": 1.0,
    "GLOBAL_POSITION_INT": 0.2, "ATTITUDE": 0.1, "VFR_HUD": 0.25, "MISSION_CURRENT": 1.0,
    "HOME_POSITION": 5.0, "EXTENDED_SYS_STATE": 1.0,
}
_MSG_IDS = {"HEARTBEAT": 0, "SYS_STATUS": 1, "SYSTEM_TIME": 2, "GPS_RAW_INT": 24,
            "ATTITUDE": 30, "GLOBAL_POSITION_INT": 33, "MISSION_CURRENT": 42, "VFR_HUD": 74,
            "AUTOPILOT_VERSION": 148, "HOME_POSITION": 242, "EXTENDED_SYS_STATE": 245}
_NAMES_BY_ID = {v: k for k, v in _MSG_IDS.items()}

# MAV_DATA_STREAM groups (ArduPilot's SRx_ stream contents, the messages we send)
_STREAMS = {
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "GPS_RAW_INT", "MISSION_CURRENT"),
    mavlink.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT",),
    mavlink.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE",),
    mavlink.MAV_DATA_STREAM_EXTRA2: ("VFR_HUD",),
    mavlink.MAV_DATA_STREAM_EXTRA3: ("SYSTEM_TIME",),
}
_STREAMS[mavlink.MAV_DATA_STREAM_ALL] = tuple(n for names in _STREAMS.values() for n in names)

_CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                 | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
                 | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                 | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT)


def _chunked_statustext(severity: int, text: str) -> list:
    """STATUSTEXT as PX4 sends a long text (streams/STATUSTEXT.hpp): 50-byte chunks sharing one
    id, chunk_seq counting up; a chunk shorter than 50 bytes ends the text."""
    global _STATUSTEXT_ID
    _STATUSTEXT_ID = (_STATUSTEXT_ID + 1) & 0xFFFF or 1
    raw = text.encode()
    chunks = [raw[i:i + 50] for i in range(0, len(raw), 50)] or [b""]
    if len(chunks[-1]) == 50:
        chunks.append(b"")
    return [mavlink.MAVLink_statustext_message(severity, c, _STATUSTEXT_ID, k) for k, c in enumerate(chunks)]


_STATUSTEXT_ID = 0

# ArduPilot's parameter reads (libraries/GCS_MAVLink/GCS_Param.cpp): param_requests holds 20
# pending requests (one more is dropped), and send_parameter_async_replies sends 5 per call
PARAM_REQUESTS_PENDING = 20
PARAM_REPLIES_PER_TICK = 5


class SimError(ConvoyMavError):
    """A fake vehicle or fleet was configured wrongly (one line, names the field)."""


def signing_key_from(text: str | bytes | None) -> bytes | None:
    """A 32-byte MAVLink signing key: raw 32 bytes, 64 hex digits, or a passphrase hashed with
    SHA-256 (as MAVProxy's `signing setup` does)."""
    if text is None:
        return None
    if isinstance(text, bytes):
        if len(text) != 32:
            raise SimError(f"signing_key: {len(text)} bytes given; expected 32 bytes, 64 hex digits or a passphrase")
        return text
    if not text:
        raise SimError("signing_key: empty; expected 64 hex digits or a passphrase")
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode()).digest()


@dataclass(frozen=True, kw_only=True)
class VehicleConfig:
    """Everything that defines one fake vehicle. Altitudes AMSL in metres, speeds m/s."""

    sysid: int
    autopilot: str = "ardupilot"
    home_lat_deg: float = -35.363262
    home_lon_deg: float = 149.165237
    home_alt_amsl_m: float = 584.0
    airspeed_mps: float = 22.0
    max_bank_deg: float = 45.0
    wind_speed_mps: float = 0.0
    wind_from_deg: float = 0.0
    gust_mps: float = 0.0
    airborne: bool = False
    start_alt_m: float = 100.0
    start_heading_deg: float = 0.0       # compass heading it is lined up on at power-on
    seed: int = 0
    signing_key: bytes | None = None
    state_path: Path | None = None
    capacity: int | None = None          # mission items; default from the personality
    physics_dt_s: float = 0.1            # simulated seconds per Aircraft.step (it sub-steps at 50 Hz)
    reboot_s: float = 1.5                # wall seconds a reboot keeps the vehicle silent
    # Power-on like a real ArduPlane (SITL): for boot_s simulated seconds after each boot no GPS
    # fix (GPS_RAW_INT fix 1, position 0,0), no home (no HOME_POSITION, GET_HOME_POSITION
    # FAILED, home slot reads 0,0), arming refused by pre-arm checks; and during the first
    # quarter of it MISSION_COUNT is answered NO_SPACE (mission storage not ready). 0: ready.
    boot_s: float = 0.0
    intervals_s: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_INTERVALS_S))
    params: dict[str, float] = field(default_factory=dict)

    def __post_init__(self):
        if not 1 <= self.sysid <= 255:
            raise SimError(f"sysid: {self.sysid} is out of range; expected 1..255")
        if not -90 <= self.home_lat_deg <= 90 or not -180 <= self.home_lon_deg <= 180:
            raise SimError(f"home: ({self.home_lat_deg}, {self.home_lon_deg}) is not a latitude/longitude in degrees")
        if self.physics_dt_s <= 0:
            raise SimError(f"physics_dt_s: {self.physics_dt_s}; expected > 0")
        if not (0.0 <= self.boot_s < math.inf):
            raise SimError(f"boot_s: {self.boot_s}; expected 0 or more simulated seconds")
        get_personality(self.autopilot)


def _aircraft_module():
    from convoy_mav.sim import aircraft  # the flight model (owned by the air side)
    return aircraft


class Vehicle:
    """One fake autopilot. Not thread-safe: the fleet calls it from one thread under a lock."""

    def __init__(self, config: VehicleConfig, *, now_s: float | None = None,
                 unix_time: Callable[[], float] = time.time):
        self.config = config
        self.sysid = config.sysid
        self.personality: Personality = get_personality(config.autopilot)
        self._unix_time = unix_time
        self.mav = mavlink.MAVLink(None, srcSystem=config.sysid, srcComponent=1)
        self.mav.robust_parsing = True
        if config.signing_key is not None:
            self._setup_signing(config.signing_key)
        self.sent_count = 0
        self.rejected_count = 0                  # packets dropped for bad or missing signature
        self.offline_until_s: float | None = None
        self._state_memory: dict | None = None   # state when no state_path is given
        self._boot(time.monotonic() if now_s is None else now_s)

    # -- life cycle ------------------------------------------------------------------------
    def _setup_signing(self, key: bytes) -> None:
        s = self.mav.signing
        s.secret_key = key
        s.sign_outgoing = True
        s.link_id = 0
        s.allow_unsigned_callback = None
        s.timestamp = int((max(self._unix_time(), _SIGNING_EPOCH_UNIX_S) - _SIGNING_EPOCH_UNIX_S) * 100_000)

    def _load_state(self) -> dict | None:
        path = self.config.state_path
        if path is None:
            return self._state_memory
        path = Path(path)
        if not path.exists():
            return None
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise SimError(f"state file {path}: unreadable ({exc}); expected JSON written by convoy-mav sim") from None
        if data.get("version") != STATE_VERSION or data.get("autopilot") != self.personality.name:
            raise SimError(f"state file {path}: version {data.get('version')!r} autopilot "
                           f"{data.get('autopilot')!r}; expected version {STATE_VERSION} for {self.personality.name}")
        return data

    def _boot(self, now_s: float) -> None:
        cfg = self.config
        state = self._load_state()
        params = dict(cfg.params)             # the flight model adds its own defaults
        store = None
        if state:
            params.update({k: float(v) for k, v in state.get("params", {}).items()})
            store = {int(t): [WireItem.from_json(i) for i in items]
                     for t, items in state.get("missions", {}).items()}
        mod = _aircraft_module()
        self._SimItem = mod.SimItem
        self.aircraft = mod.Aircraft(
            personality=self.personality.name, home_lat_deg=cfg.home_lat_deg,
            home_lon_deg=cfg.home_lon_deg, home_alt_amsl_m=cfg.home_alt_amsl_m,
            airspeed_mps=cfg.airspeed_mps, max_bank_deg=cfg.max_bank_deg,
            wind_speed_mps=cfg.wind_speed_mps, wind_from_deg=cfg.wind_from_deg,
            gust_mps=cfg.gust_mps, params=params, seed=cfg.seed,
            start_airborne=cfg.airborne, start_alt_m=cfg.start_alt_m,
            start_heading_deg=cfg.start_heading_deg)
        # one parameter table, shared with the flight model so PARAM_SET takes effect at once
        self.params: dict[str, float] = self.aircraft.params
        for name, value in self.personality.default_params.items():
            self.params.setdefault(name, value)
        self._texts: list = []                    # STATUSTEXTs sent on the next poll
        self._param_requests: list[tuple[str, int]] = []   # ArduPilot: PARAM_REQUEST_READs queued
        self._param_tick: float | None = None
        self._param_sent_in_tick = 0
        self.mission_rejection: str | None = None  # PX4: why its feasibility check refused the mission
        capacity = cfg.capacity or int(params.get("MIS_TOTAL", self.personality.max_items_default))
        self.protocol = MissionServer(self.personality, capacity=capacity, home=self.home_item,
                                      on_change=self._mission_changed,
                                      current_seq=self._current_for_download,
                                      can_clear=lambda: self.aircraft.mode != "AUTO"
                                      or self.personality.name != "ardupilot",
                                      storage_ready=lambda: self.uptime_s >= 0.25 * cfg.boot_s,
                                      store=store)
        self._push_mission()
        if state is None and cfg.state_path is not None:
            self._save_state()                      # a bad --state-dir fails now, not mid-flight
        self.boot_wall_s = now_s
        self.boot_sim_s = self.aircraft.time_s
        self._intervals = dict(cfg.intervals_s)
        self._next_due = {name: now_s for name in self._intervals}
        self._reached_repeats: list[int] = []      # PX4 repeats MISSION_ITEM_REACHED
        self._boot_messages = [statustext(6, "ArduPlane V4.6.0 (fake convoy-mav)" if self.personality.name == "ardupilot"
                                          else "PX4 v1.15.0 (fake convoy-mav)")] + self._texts
        self._texts = []

    def _next_event_seq(self) -> int:
        self._event_seq = getattr(self, "_event_seq", -1) + 1
        return self._event_seq

    @property
    def uptime_s(self) -> float:
        """Simulated seconds since this vehicle last powered on."""
        return self.aircraft.time_s - self.boot_sim_s if hasattr(self, "boot_sim_s") else 0.0

    @property
    def booting(self) -> bool:
        """Still without GPS fix and home after power-on (VehicleConfig.boot_s)."""
        return self.uptime_s < self.config.boot_s

    def _current_for_download(self) -> int:
        seq = self.aircraft.current_seq
        return -1 if self.personality.home_slot and seq < 1 else seq

    def reboot(self, now_s: float) -> None:
        """Go silent for `reboot_s` wall seconds, then boot again from the persisted state."""
        self._save_state()
        self.offline_until_s = now_s + self.config.reboot_s

    @property
    def online(self) -> bool:
        return self.offline_until_s is None

    def _check_reboot(self, now_s: float) -> None:
        if self.offline_until_s is not None and now_s >= self.offline_until_s:
            self.offline_until_s = None
            self._boot(now_s)

    # -- state -----------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {"version": STATE_VERSION, "autopilot": self.personality.name, "sysid": self.sysid,
                "params": self.params,
                "missions": {str(t): [i.to_json() for i in self.protocol.store[t]] for t in MISSION_TYPES}}

    def _save_state(self) -> None:
        state = self.state_dict()
        if self.config.state_path is None:
            self._state_memory = json.loads(json.dumps(state))
        else:
            try:
                atomic_write_text(self.config.state_path, json.dumps(state, indent=1, allow_nan=False))
            except OSError as exc:
                raise SimError(f"state file {self.config.state_path}: cannot write ({exc.strerror}); "
                               "expected a writable --state-dir") from None

    def _mission_changed(self, mission_type: int) -> None:
        if mission_type == MISSION:
            self._push_mission()
        self._save_state()

    def _push_mission(self) -> None:
        items = self.protocol.mission_items()
        uploaded_current = self.protocol.take_uploaded_current()
        if self.personality.name == "px4":
            # PX4's navigator checks every new mission (FeasibilityChecker); a rejected one stays
            # stored but MISSION_START is denied
            self.mission_rejection = feasibility.check(
                items, self.params, home_alt_amsl_m=self.config.home_alt_amsl_m,
                landed=not self.aircraft.armed) if items else None
            if self.mission_rejection:
                # an EVENT only: navigator's FeasibilityChecker has no STATUSTEXT publisher
                t_ms = self.time_boot_ms() if hasattr(self, "boot_sim_s") else 0
                evs = feasibility.rejection_events(self.mission_rejection, t_ms, self._next_event_seq())
                self._event_seq += len(evs) - 1
                self._texts.extend(evs)
        self.aircraft.set_mission([self._SimItem(seq=i.seq, frame=i.frame, command=i.command,
                                                 param1=i.param1, param2=i.param2, param3=i.param3,
                                                 param4=i.param4, x=i.x, y=i.y, z=i.z,
                                                 autocontinue=i.autocontinue) for i in items],
                                  current_seq=uploaded_current if self.personality.name == "px4" else -1)

    def load_mission(self, items: list[WireItem]) -> None:
        """Store a mission directly (benchmarks and fixtures; a GCS uploads over MAVLink)."""
        self.protocol.store[MISSION] = [replace(i, seq=n) for n, i in enumerate(items)]
        self._mission_changed(MISSION)

    @property
    def mission(self) -> list[WireItem]:
        """The mission as a download returns it (ArduPilot: item 0 is the current home)."""
        return self.protocol.mission_items()

    def home_item(self) -> WireItem:
        c = self.config
        if self.booting:        # ArduPilot reads back its AHRS home, all zeros until it is set
            return WireItem(seq=0, frame=0, command=16, x=0, y=0, z=0.0)
        return WireItem(seq=0, frame=0, command=16, x=int(round(c.home_lat_deg * 1e7)),
                        y=int(round(c.home_lon_deg * 1e7)), z=round(c.home_alt_amsl_m, 2))

    # -- wire ------------------------------------------------------------------------------
    def pack(self, msgs) -> list[bytes]:
        out = []
        for m in msgs:
            out.append(m.pack(self.mav))
        self.sent_count += len(out)
        return out

    def receive(self, data: bytes, now_s: float) -> list[bytes]:
        """Parse one datagram; return the datagrams this vehicle sends in reply."""
        self._check_reboot(now_s)
        if not self.online:
            return []
        try:
            msgs = self.mav.parse_buffer(data) or []
        except mavlink.MAVError:
            self.rejected_count += 1
            return []
        replies = []
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                if "signature" in str(getattr(msg, "reason", "")).lower():
                    self.rejected_count += 1
                continue
            if self.config.signing_key is not None and not msg.get_signed():
                self.rejected_count += 1          # belt and braces: pymavlink already refuses these
                continue
            replies.extend(self.handle(msg, now_s))
        return self.pack(replies)

    def poll(self, now_s: float) -> list[bytes]:
        """Timers: protocol re-requests/give-ups and telemetry due at `now_s` (wall)."""
        self._check_reboot(now_s)
        if not self.online:
            return []
        out = list(self._boot_messages) + self._texts
        self._boot_messages = []
        self._texts = []
        out.extend(self.protocol.tick(now_s))
        out.extend(self._param_replies(now_s))
        for name, interval in self._intervals.items():
            if interval <= 0:
                continue
            due = self._next_due.get(name, now_s)
            if now_s >= due:
                # keep the phase but never burst to catch up after a stall
                self._next_due[name] = max(due + interval, now_s)
                m = self._build(name, now_s)
                if m is not None:
                    out.append(m)
                if name == "MISSION_CURRENT" and self._reached_repeats:
                    seq = self._reached_repeats.pop(0)
                    out.append(mavlink.MAVLink_mission_item_reached_message(seq))
        return self.pack(out)

    def advance(self, dt_s: float) -> list[bytes]:
        """Fly `dt_s` simulated seconds; return the event messages it produced."""
        if not self.online or dt_s <= 0:
            return []
        out = []
        step = self.config.physics_dt_s
        remaining = dt_s
        ap = self.personality.name != "px4"
        while remaining > 1e-9:
            h = step if remaining > step else remaining
            events = self.aircraft.step(h)
            if ap:
                # ArduPilot keeps one pending MISSION_ITEM_REACHED (GCS_MAVLINK::
                # send_mission_item_reached_message): items completed together report the last
                last = max((i for i, ev in enumerate(events) if ev.kind == "reached"), default=-1)
                events = [ev for i, ev in enumerate(events) if ev.kind != "reached" or i == last]
            for ev in events:
                out.extend(self._event_messages(ev))
            remaining -= h
        return self.pack(out)

    def _event_messages(self, ev) -> list:
        if ev.kind == "reached":
            if self.personality.name == "px4":
                self._reached_repeats = [ev.seq] * 10
            return [mavlink.MAVLink_mission_item_reached_message(ev.seq)]
        if ev.kind == "current":
            return [self._mission_current()]
        if ev.kind == "text":
            return [statustext(ev.severity, ev.text)]
        if ev.kind in ("mode", "armed", "disarmed", "landed"):
            return [self._heartbeat()]
        return []

    # -- telemetry builders ----------------------------------------------------------------
    def time_boot_ms(self) -> int:
        return int((self.aircraft.time_s - self.boot_sim_s) * 1000) & 0xFFFFFFFF

    def _heartbeat(self):
        a = self.aircraft
        mode = a.mode if a.mode in self.personality.modes else "MANUAL"
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_FIXED_WING, self.personality.autopilot,
            self.personality.base_mode(mode, a.armed), self.personality.custom_mode(mode),
            mavlink.MAV_STATE_ACTIVE if a.armed else mavlink.MAV_STATE_STANDBY, 3)

    def _mission_current(self):
        n = self.protocol.count(MISSION)
        total = n - 1 if self.personality.home_slot and n else n
        a = self.aircraft
        if total <= 0 or self.mission_rejection:
            # PX4 update_mission_state: no mission, or one its feasibility check refused
            state = mavlink.MISSION_STATE_NO_MISSION
        elif a.mode == "AUTO" and a.armed:
            state = mavlink.MISSION_STATE_ACTIVE
        elif a.current_seq >= n:
            state = mavlink.MISSION_STATE_COMPLETE
        else:
            state = mavlink.MISSION_STATE_NOT_STARTED
        if self.personality.name == "px4":       # MISSION_MODE_ACTIVE 1 / SUSPENDED 2 (update_mission_state)
            mode = 1 if a.mode == "AUTO" else 2
        else:
            mode = 1 if a.mode == "AUTO" else 0
        return mavlink.MAVLink_mission_current_message(max(0, a.current_seq), max(0, total), state, mode)

    def _home_position(self):
        c = self.config
        return mavlink.MAVLink_home_position_message(
            int(round(c.home_lat_deg * 1e7)), int(round(c.home_lon_deg * 1e7)),
            int(round(c.home_alt_amsl_m * 1000)), 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
            int((self.aircraft.time_s - self.boot_sim_s) * 1e6))

    def _autopilot_version(self):
        return mavlink.MAVLink_autopilot_version_message(
            _CAPABILITIES, (4 << 24) | (6 << 16) | (0 << 8) | 255, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
            0, 0, 0x53494D00 + self.sysid, [0] * 18)

    def _build(self, name: str, now_s: float):
        a = self.aircraft
        t_ms = self.time_boot_ms()
        if name == "HEARTBEAT":
            return self._heartbeat()
        if name == "GLOBAL_POSITION_INT" and self.booting:
            return mavlink.MAVLink_global_position_int_message(t_ms, 0, 0, 0, 0, 0, 0, 0, 65535)
        if name == "GLOBAL_POSITION_INT":
            return mavlink.MAVLink_global_position_int_message(
                t_ms, int(round(a.lat_deg * 1e7)), int(round(a.lon_deg * 1e7)),
                int(round(a.alt_amsl_m * 1000)), int(round(a.relative_alt_m * 1000)),
                int(round(a.vel_north_mps * 100)), int(round(a.vel_east_mps * 100)),
                int(round(-a.climb_mps * 100)), int(round(a.heading_deg * 100)) % 36000)
        if name == "ATTITUDE":
            yaw = math.radians(a.yaw_deg)
            yaw = (yaw + math.pi) % (2 * math.pi) - math.pi
            return mavlink.MAVLink_attitude_message(t_ms, math.radians(a.roll_deg), math.radians(a.pitch_deg),
                                                    yaw, 0.0, 0.0, 0.0)
        if name == "VFR_HUD":
            return mavlink.MAVLink_vfr_hud_message(a.airspeed_mps, a.groundspeed_mps, int(round(a.heading_deg)) % 360,
                                                   int(round(a.throttle_pct)), a.alt_amsl_m, a.climb_mps)
        if name == "SYS_STATUS":
            sensors = 0x0020_FC2F
            # battery as the fake draws it (aircraft._drain): mV, cA, percent (-1: no capacity set)
            return mavlink.MAVLink_sys_status_message(sensors, sensors, sensors, 150,
                                                      int(round(a.battery_v * 1000)), int(round(a.battery_a * 100)),
                                                      a.battery_remaining_pct, 0, 0, 0, 0, 0, 0, 0, 0, 0)
        if name == "SYSTEM_TIME":
            return mavlink.MAVLink_system_time_message(int(self._unix_time() * 1e6), t_ms)
        if name == "GPS_RAW_INT" and self.booting:
            return mavlink.MAVLink_gps_raw_int_message(
                int((a.time_s - self.boot_sim_s) * 1e6), mavlink.GPS_FIX_TYPE_NO_FIX, 0, 0, 0,
                65535, 65535, 0, 65535, 0)
        if name == "GPS_RAW_INT":
            return mavlink.MAVLink_gps_raw_int_message(
                int((a.time_s - self.boot_sim_s) * 1e6), 3, int(round(a.lat_deg * 1e7)), int(round(a.lon_deg * 1e7)),
                int(round(a.alt_amsl_m * 1000)), 80, 120, int(round(a.groundspeed_mps * 100)),
                int(round(a.heading_deg * 100)) % 36000, 12)
        if name == "MISSION_CURRENT":
            return self._mission_current()
        if name == "HOME_POSITION":
            return None if self.booting else self._home_position()
        if name == "EXTENDED_SYS_STATE":
            landed = mavlink.MAV_LANDED_STATE_IN_AIR if a.relative_alt_m > 1.0 else mavlink.MAV_LANDED_STATE_ON_GROUND
            return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_FW, landed)
        if name == "AUTOPILOT_VERSION":
            return self._autopilot_version()
        return None

    # -- message handling ------------------------------------------------------------------
    def _for_me(self, msg) -> bool:
        ts = getattr(msg, "target_system", None)
        if ts is None:
            return True
        if ts not in (0, self.sysid):
            return False
        tc = getattr(msg, "target_component", 0)
        return tc in (0, 1)

    def handle(self, msg, now_s: float) -> list:
        """Decoded message in -> messages out (unpacked pymavlink objects)."""
        t = msg.get_type()
        if t.startswith("MISSION_") and t not in ("MISSION_SET_CURRENT",):
            if not self._for_me(msg):
                return []
            return self.protocol.handle(msg, now_s)
        if not self._for_me(msg):
            return []
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if t == "COMMAND_LONG":
            return self._command(msg.command, (msg.param1, msg.param2, msg.param3, msg.param4,
                                               msg.param5, msg.param6, msg.param7), src, is_int=False)
        if t == "COMMAND_INT":
            return self._command(msg.command, (msg.param1, msg.param2, msg.param3, msg.param4,
                                               msg.x, msg.y, msg.z), src, is_int=True, frame=msg.frame)
        if t == "MISSION_SET_CURRENT":
            return self._set_current(msg.seq)
        if t == "SET_MODE":
            mode = self.personality.mode_from_custom(msg.custom_mode) \
                if msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else None
            ok = mode is not None and self.aircraft.set_mode(mode)
            out = [self._heartbeat()] if ok else []
            if self.personality.name == "ardupilot":   # ArduPilot acks SET_MODE with command=11
                out.append(self._ack(11, mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_FAILED, src))
            return out
        if t == "PARAM_REQUEST_LIST":
            return [self._param_value(i) for i in range(len(self.params))]
        if t == "PARAM_REQUEST_READ":
            pid = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="replace")
            pid = pid.rstrip("\x00")
            if self.personality.name != "ardupilot":
                return self._param_read(pid, msg.param_index)
            # ArduPilot (GCS_Param.cpp handle_param_request_read): queued for its IO timer, a
            # request dropped while PARAM_REQUESTS_PENDING are waiting; answered by poll() (the
            # same tick: the fleet polls right after delivering) through _param_replies
            if len(self._param_requests) < PARAM_REQUESTS_PENDING:
                self._param_requests.append((pid, int(msg.param_index)))
            return []
        if t == "PARAM_SET":
            pid = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="replace")
            pid = pid.rstrip("\x00")
            if pid not in self.params or not math.isfinite(msg.param_value):
                return []                                  # real autopilots stay silent
            self.params[pid] = float(msg.param_value)
            self.aircraft.params[pid] = float(msg.param_value)
            self._save_state()
            # ArduPilot announces a changed parameter with param_index -1 (GCS::send_parameter_value)
            index = -1 if self.personality.name == "ardupilot" else sorted(self.params).index(pid)
            return [self._param_value(sorted(self.params).index(pid), reply_index=index)]
        if t == "REQUEST_DATA_STREAM":
            return self._data_stream(msg.req_stream_id, msg.req_message_rate, msg.start_stop)
        if t == "TIMESYNC":
            if msg.tc1 == 0:
                return [mavlink.MAVLink_timesync_message(int(time.monotonic_ns()), msg.ts1)]
            return []
        return []

    def _data_stream(self, stream_id: int, rate_hz: int, start: int) -> list:
        """Legacy REQUEST_DATA_STREAM (MAVProxy sends it; ArduPilot honours it as SRx_* rates)."""
        names = _STREAMS.get(stream_id)
        if names is None:
            return []
        for name in names:
            if not start or rate_hz <= 0:
                self._intervals[name] = 0.0
            else:
                self._intervals[name] = max(1.0 / rate_hz, 0.02)
        return []

    def _param_value(self, index: int, reply_index: int | None = None):
        """PARAM_VALUE of the index-th parameter (by name); `reply_index` is the param_index it
        carries (default `index`; -1 goes out as 65535, the uint16 field's -1)."""
        names = sorted(self.params)
        name = names[index]
        idx = index if reply_index is None else reply_index
        return mavlink.MAVLink_param_value_message(name.encode(), float(self.params[name]),
                                                   mavlink.MAV_PARAM_TYPE_REAL32, len(names), idx & 0xFFFF)

    def _param_read(self, pid: str, param_index: int) -> list:
        """The answer to one PARAM_REQUEST_READ: nothing for a name or index it does not have
        (ArduPilot's param_io_timer returns when AP_Param::find fails; PX4 likewise sends none).
        ArduPilot answers a read by name with the request's param_index, -1."""
        names = sorted(self.params)
        if param_index >= 0:
            return [self._param_value(param_index)] if param_index < len(names) else []
        if pid not in self.params:
            return []
        i = names.index(pid)
        return [self._param_value(i, reply_index=-1 if self.personality.name == "ardupilot" else i)]

    def _param_replies(self, now_s: float) -> list:
        """ArduPilot's queued PARAM_REQUEST_READ answers: at most PARAM_REPLIES_PER_TICK per main-loop
        tick (send_parameter_async_replies sends up to 5 per call; its reply buffer holds 5)."""
        if not self._param_requests:
            return []
        period = self.personality.main_loop_period_s
        tick = math.floor(now_s / period) if period > 0 else now_s
        if tick != self._param_tick:
            self._param_tick, self._param_sent_in_tick = tick, 0
        out = []
        while self._param_requests and self._param_sent_in_tick < PARAM_REPLIES_PER_TICK:
            pid, index = self._param_requests.pop(0)
            self._param_sent_in_tick += 1
            out.extend(self._param_read(pid, index))
        return out

    def _ack(self, command: int, result: int, src) -> object:
        return mavlink.MAVLink_command_ack_message(command, result, 0, 0, src[0], src[1])

    def _set_current(self, seq: int) -> list:
        """MISSION_SET_CURRENT: success is a MISSION_CURRENT broadcast, failure a STATUSTEXT."""
        if self.protocol.busy and self.personality.name == "px4":
            return [statustext(2, "WPM: IGN WP CURR CMD: Busy")]
        n = self.protocol.count(MISSION)
        if self.personality.home_slot and seq == 0 and n > 1:
            seq = 1                                         # ArduPilot never flies the home slot
        if self.personality.name == "px4" and self.aircraft.mode == "AUTO" and seq == self.aircraft.current_seq:
            # PX4: the same index again publishes an unchanged mission topic, which the navigator
            # ignores (MissionBase::checkMissionDataChanged): the item is not restarted
            return [self._mission_current()]
        if not 0 <= seq < n or not self.aircraft.set_current(seq):
            return [statustext(2, "WPM: WP CURR CMD: Not in list" if self.personality.name == "px4"
                               else f"Mission seq {seq} not valid")]
        return [self._mission_current()]

    def _command(self, command: int, p, src, *, is_int: bool, frame: int = 0) -> list:
        a = self.aircraft
        R = mavlink
        if command == R.MAV_CMD_COMPONENT_ARM_DISARM and p[0] > 0.5 and self.booting and not a.armed:
            text = ("PreArm: GPS 1: Bad fix" if self.personality.name == "ardupilot"
                    else "Preflight Fail: GPS fix too low")
            return [self._ack(command, R.MAV_RESULT_FAILED, src), statustext(3, text)]
        if command == R.MAV_CMD_GET_HOME_POSITION:
            if self.booting:                  # ArduPilot: home not set -> MAV_RESULT_FAILED
                return [self._ack(command, R.MAV_RESULT_FAILED, src)]
            return [self._ack(command, R.MAV_RESULT_ACCEPTED, src), self._home_position()]
        if command == R.MAV_CMD_COMPONENT_ARM_DISARM:
            ok = a.arm(p[0] > 0.5)
            return [self._ack(command, R.MAV_RESULT_ACCEPTED if ok else R.MAV_RESULT_FAILED, src), self._heartbeat()]
        if command == R.MAV_CMD_DO_SET_MODE:
            mode = self.personality.mode_from_command(p[0], p[1], p[2])
            ok = mode is not None and a.set_mode(mode)
            return [self._ack(command, R.MAV_RESULT_ACCEPTED if ok else R.MAV_RESULT_FAILED, src)] + \
                ([self._heartbeat()] if ok else [])
        if command == R.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            ok = a.set_mode("RTL")
            return [self._ack(command, R.MAV_RESULT_ACCEPTED if ok else R.MAV_RESULT_FAILED, src)]
        if command == R.MAV_CMD_MISSION_START:
            if self.personality.name == "px4" and (self.mission_rejection or not self.protocol.count(MISSION)):
                # Commander.cpp: no valid mission (auto_mission_missing) -> DENIED
                ev = feasibility.event_for("Mission start denied", self.time_boot_ms(), self._next_event_seq())
                return [*_chunked_statustext(2, "Mission start denied! No valid mission\t"), ev,
                        self._ack(command, R.MAV_RESULT_DENIED, src)]
            if self.protocol.count(MISSION) <= (1 if self.personality.home_slot else 0):
                return [self._ack(command, R.MAV_RESULT_FAILED, src), statustext(3, "Mission: no items")]
            first = int(p[0])
            ok = a.start_mission()
            if ok and first > 0:
                ok = a.set_current(first)
            return [self._ack(command, R.MAV_RESULT_ACCEPTED if ok else R.MAV_RESULT_FAILED, src),
                    self._heartbeat(), self._mission_current()]
        if command == R.MAV_CMD_DO_SET_MISSION_CURRENT:
            if self.personality.name == "px4":
                # no PX4 module handles it: Commander::handle_command answers UNSUPPORTED (its
                # default case); PX4 changes the current item by MISSION_SET_CURRENT only
                return [self._ack(command, R.MAV_RESULT_UNSUPPORTED, src)]
            out = self._set_current(int(p[0]))
            ok = out and out[0].get_type() == "MISSION_CURRENT"
            return [self._ack(command, R.MAV_RESULT_ACCEPTED if ok else R.MAV_RESULT_DENIED, src)] + out
        if command == R.MAV_CMD_DO_LAND_START:
            if self.personality.name == "px4":
                # Navigator::run: land start available -> MISSION_START from its index, ACCEPTED;
                # else "planned mission landing not available", CANCELLED
                ok = a.jump_to_landing_sequence() is not None
                return [self._ack(command, R.MAV_RESULT_ACCEPTED if ok else R.MAV_RESULT_CANCELLED, src)] + \
                    ([self._heartbeat(), self._mission_current()] if ok else [])
            # ArduPlane GCS_MAVLINK_Plane::handle_command_int_packet: jump_to_landing_sequence,
            # then mode AUTO, ACCEPTED; else FAILED (AP_Mission says why)
            if a.jump_to_landing_sequence() is None:
                return [self._ack(command, R.MAV_RESULT_FAILED, src), statustext(4, "Unable to start landing sequence")]
            return [self._ack(command, R.MAV_RESULT_ACCEPTED, src), statustext(6, "Landing sequence start"),
                    self._heartbeat(), self._mission_current()]
        if command == R.MAV_CMD_DO_CHANGE_SPEED:
            ok = a.change_speed(int(p[0]), float(p[1]), float(p[2]) if math.isfinite(p[2]) else -1.0)
            return [self._ack(command, R.MAV_RESULT_ACCEPTED if ok else R.MAV_RESULT_FAILED, src)]
        if command == R.MAV_CMD_DO_REPOSITION:
            if not is_int and self.personality.name == "ardupilot":
                return [self._ack(command, R.MAV_RESULT_UNSUPPORTED, src)]   # Plane: COMMAND_INT only
            if is_int:
                lat, lon = p[4] / 1e7, p[5] / 1e7
                alt = p[6]                                    # -> metres above home
                if frame in (R.MAV_FRAME_GLOBAL, R.MAV_FRAME_GLOBAL_INT):
                    alt -= self.config.home_alt_amsl_m
                elif frame not in (R.MAV_FRAME_GLOBAL_RELATIVE_ALT, R.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
                    return [self._ack(command, R.MAV_RESULT_DENIED, src)]
            else:                                             # PX4 COMMAND_LONG: degrees, AMSL
                lat, lon, alt = p[4], p[5], p[6] - self.config.home_alt_amsl_m
            if not (math.isfinite(lat) and math.isfinite(lon) and -90 <= lat <= 90 and -180 <= lon <= 180):
                return [self._ack(command, R.MAV_RESULT_DENIED, src)]
            if not math.isfinite(alt):
                alt = a.relative_alt_m
            if self.personality.name == "ardupilot" and a.mode != "GUIDED" \
                    and not int(p[1]) & R.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE:
                return [self._ack(command, R.MAV_RESULT_DENIED, src)]
            radius = float(p[2]) if math.isfinite(p[2]) and p[2] > 0 else 0.0
            ccw = math.isfinite(p[3]) and p[3] != 0 if self.personality.name == "ardupilot" else False
            ok = a.reposition(lat, lon, alt, radius_m=radius, ccw=ccw)
            return [self._ack(command, R.MAV_RESULT_ACCEPTED if ok else R.MAV_RESULT_FAILED, src), self._heartbeat()]
        if command == R.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN:
            if int(p[0]) != 1:
                return [self._ack(command, R.MAV_RESULT_UNSUPPORTED, src)]
            if a.armed:
                return [self._ack(command, R.MAV_RESULT_FAILED, src), statustext(3, "Reboot refused: armed")]
            self._pending_reboot = True
            return [self._ack(command, R.MAV_RESULT_ACCEPTED, src)]
        if command in (R.MAV_CMD_REQUEST_MESSAGE, R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            msg_id = 148 if command == R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES else int(p[0])
            name = _NAMES_BY_ID.get(msg_id)
            if name == "HOME_POSITION" and self.booting:
                # ArduPilot accepts the request and sends nothing until home is set
                return [self._ack(command, R.MAV_RESULT_ACCEPTED, src)]
            m = self._build(name, 0.0) if name else None
            if m is None:
                return [self._ack(command, R.MAV_RESULT_UNSUPPORTED, src)]
            return [self._ack(command, R.MAV_RESULT_ACCEPTED, src), m]
        if command == R.MAV_CMD_SET_MESSAGE_INTERVAL:
            name = _NAMES_BY_ID.get(int(p[0]))
            if name is None:
                return [self._ack(command, R.MAV_RESULT_UNSUPPORTED, src)]
            us = p[1]
            if us == 0:
                self._intervals[name] = DEFAULT_INTERVALS_S.get(name, 0.0)
            elif us < 0:
                self._intervals[name] = 0.0
            else:
                self._intervals[name] = max(us / 1e6, 0.02)
            return [self._ack(command, R.MAV_RESULT_ACCEPTED, src)]
        return [self._ack(command, R.MAV_RESULT_UNSUPPORTED, src)]

    def take_pending_reboot(self) -> bool:
        """True once after an accepted reboot command (the fleet then calls reboot())."""
        pending = getattr(self, "_pending_reboot", False)
        self._pending_reboot = False
        return pending
