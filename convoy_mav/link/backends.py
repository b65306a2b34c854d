"""Two backends with the same behaviour and errors: pymavlink (default) and MAVSDK.

A backend opens the connections, finds vehicles by system id and hands out `Vehicle`s:
  .sysid, .autopilot (MAV_AUTOPILOT number), .home() -> (lat_deg, lon_deg, alt_amsl_m) | None,
  .upload(items, progress), .download(progress), .clear()
Both raise MissionAckError / MissionTimeoutError / VehicleNotFoundError / SigningError.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Iterable

from convoy_mav.errors import LinkError
from convoy_mav.link.connection import (GCS_COMPID, GCS_SYSID, MAV_AUTOPILOT_ARDUPILOTMEGA,
                                        MAV_AUTOPILOT_PX4, GroundStation, Link, VehicleInfo,
                                        parse_endpoint)
from convoy_mav.link.errors import (MissionAckError, MissionTimeoutError, PrecheckError, SigningError,
                                    VehicleNotFoundError)
from convoy_mav.link.protocol import MissionClient, Progress, Timeouts, UploadResult
from convoy_mav.missions.items import MissionItem

BACKENDS = ("pymavlink", "mavsdk")
DOWNLOAD_WINDOW_ARDUPILOT = 8
MAV_CMD_GET_HOME_POSITION = 410
MAV_MODE_FLAG_SAFETY_ARMED = 128
MSG_ID_HOME_POSITION = 242
MSG_ID_GPS_RAW_INT = 24
MSG_ID_SYSTEM_TIME = 2


class PymavlinkVehicle:
    backend = "pymavlink"

    def __init__(self, link: Link, info: VehicleInfo, timeouts: Timeouts):
        self.link = link
        self.info = info
        self.sysid = info.sysid
        self.autopilot = info.autopilot
        # ArduPilot serves download requests independently: ask several items ahead
        window = DOWNLOAD_WINDOW_ARDUPILOT if info.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA else 1
        self.client = MissionClient(link, info.sysid, info.compid, timeouts, window=window)

    @property
    def where(self) -> str:
        return self.link.endpoint.url

    def heading_deg(self, timeout_s: float = 3.0) -> float | None:
        """Compass heading it faces (ATTITUDE yaw, asked for when none has come); None: unknown."""
        from convoy_mav.link.launch_check import read_heading_deg

        return read_heading_deg(self.link, self.sysid, self.info.compid, timeout_s)

    def home(self, timeout_s: float = 3.0) -> tuple[float, float, float] | None:
        msg = self.link.latest(self.sysid, "HOME_POSITION")
        if msg is None:
            # the whole budget for the preferred request: on a lossy link each try is a coin
            # toss (20 % loss each way: 0.64), so 3 tries failed about 1 run in 20
            msg = self.client.request_message("HOME_POSITION", MSG_ID_HOME_POSITION, timeout_s)
        if msg is None:    # older firmware: MAV_CMD_GET_HOME_POSITION
            try:
                self.client.command(MAV_CMD_GET_HOME_POSITION, (), "MAV_CMD_GET_HOME_POSITION", retries=1)
            except LinkError:
                pass
            deadline = time.monotonic() + timeout_s / 2
            while msg is None and time.monotonic() < deadline:
                msg = self.link.latest(self.sysid, "HOME_POSITION")
                time.sleep(0.05)
        if msg is None:
            return None
        return msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0

    def readiness(self):
        """What has been heard about its GPS fix, home and pre-arm checks (link.ready; no I/O)."""
        from convoy_mav.link.ready import readiness

        return readiness(self.link, self.sysid)

    def ask(self, state) -> None:
        """Ask (no wait) for what `state` lacks and the vehicle does not stream (link.ready)."""
        from convoy_mav.link.ready import LinkProbe

        LinkProbe(self.link, self.sysid, self.info.compid).ask(state)

    def armed(self) -> bool | None:
        """HEARTBEAT base_mode's MAV_MODE_FLAG_SAFETY_ARMED (None: no HEARTBEAT heard yet)."""
        hb = self.link.latest(self.sysid, "HEARTBEAT")
        return None if hb is None else bool(hb.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)

    def params(self, names: tuple[str, ...], optional: tuple[str, ...] = ()) -> dict[str, float | None]:
        """Parameter values (PARAM_REQUEST_READ); an `optional` one the vehicle lacks is None."""
        from convoy_mav.link.vehicle_params import read_params

        return read_params(self.link, self.sysid, self.info.compid, names, optional=optional)

    @property
    def sent(self) -> int:
        """Mission-protocol datagrams sent to this vehicle so far."""
        return self.client.sent

    def gps_fix_type(self) -> int | None:
        """GPS_RAW_INT.fix_type (0-1 no fix, 2 2D, 3 3D ...), asked for if not streamed; None
        if the vehicle does not say."""
        msg = self.link.latest(self.sysid, "GPS_RAW_INT", max_age_s=5.0)
        if msg is None:
            msg = self.client.request_message("GPS_RAW_INT", MSG_ID_GPS_RAW_INT, 1.0)
        return None if msg is None else int(msg.fix_type)

    def uptime_s(self) -> float | None:
        """Seconds since the vehicle booted, in its own time (time_boot_ms), or None."""
        for mtype in ("SYSTEM_TIME", "ATTITUDE", "GLOBAL_POSITION_INT"):
            msg = self.link.latest(self.sysid, mtype, max_age_s=2.0)
            if msg is not None:
                return msg.time_boot_ms / 1000.0
        msg = self.client.request_message("SYSTEM_TIME", MSG_ID_SYSTEM_TIME, 1.0)
        return None if msg is None else msg.time_boot_ms / 1000.0

    def upload(self, items: list[MissionItem], progress: Progress | None = None) -> UploadResult:
        return self.client.upload(items, progress)

    def mission_check(self, count: int, since_s: float) -> str | None:
        """PX4: the vehicle's verdict on the mission it now holds (MissionClient.mission_check)."""
        return self.client.mission_check(count, since_s)

    def download(self, progress: Progress | None = None) -> list[MissionItem]:
        return self.client.download(progress)

    def clear(self) -> None:
        self.client.clear()


class PymavlinkBackend:
    name = "pymavlink"

    def __init__(self, endpoints: Iterable[str], *, signing_key: bytes | None = None,
                 timeouts: Timeouts = Timeouts()):
        self.gs = GroundStation(endpoints, signing_key=signing_key)
        self.signing = signing_key is not None
        self.timeouts = timeouts

    def close(self) -> None:
        self.gs.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def discover(self, timeout_s: float = 3.0) -> list[int]:
        return sorted(self.gs.discover(timeout_s=timeout_s))

    def vehicles(self, sysids: Iterable[int], timeout_s: float = 5.0) -> dict[int, PymavlinkVehicle]:
        found = self.gs.require(sysids, timeout_s=timeout_s)
        if not self.signing:
            signed = [s for s, (_, info) in found.items() if info.signed]
            if signed:
                raise SigningError(f"sysid {', '.join(map(str, signed))} signs its MAVLink 2 packets and "
                                   f"will refuse unsigned commands; pass its --signing-key")
        return {s: PymavlinkVehicle(link, info, self.timeouts) for s, (link, info) in found.items()}


# -- MAVSDK ---------------------------------------------------------------------------------
# MissionRawResult -> MAV_MISSION_RESULT, so both backends raise the same MissionAckError codes
_MAVSDK_TO_ACK = {"ERROR": 1, "UNSUPPORTED": 3, "TOO_MANY_MISSION_ITEMS": 4, "INVALID_ARGUMENT": 5,
                  "DENIED": 14, "BUSY": 14, "INVALID_SEQUENCE": 13, "TRANSFER_CANCELLED": 15,
                  "PROTOCOL_ERROR": 1}
_MAVSDK_AUTOPILOT = {"PX4": MAV_AUTOPILOT_PX4, "ARDUPILOT": MAV_AUTOPILOT_ARDUPILOTMEGA, "GENERIC": 0,
                     "UNKNOWN": 0}


class MavsdkVehicle:
    backend = "mavsdk"

    def __init__(self, owner: "MavsdkBackend", system, sysid: int):
        from mavsdk.plugins.mission_raw import MissionRaw
        from mavsdk.plugins.telemetry import Telemetry

        self.system = system
        self.sysid = sysid
        self.autopilot = _MAVSDK_AUTOPILOT.get(system.autopilot_type().name, 0)
        self.mission = MissionRaw(system)
        self.telemetry = Telemetry(system)
        self.where = owner.where

    def heading_deg(self, timeout_s: float = 3.0) -> float | None:
        """Compass heading it faces (MAVSDK telemetry heading); None: unknown."""
        try:
            return float(self.telemetry.heading().heading_deg) % 360.0
        except Exception:       # no telemetry yet, or an API without it: not judged
            return None

    def home(self, timeout_s: float = 3.0) -> tuple[float, float, float] | None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            h = self.telemetry.home()
            if not math.isnan(h.latitude_deg) and not (h.latitude_deg == 0 and h.longitude_deg == 0):
                return h.latitude_deg, h.longitude_deg, h.absolute_altitude_m
            time.sleep(0.1)
        return None

    def readiness(self):
        """Its home as MAVSDK telemetry has it (link.ready.Readiness; MAVSDK asks by itself)."""
        from convoy_mav.link.ready import Readiness

        try:
            h = self.telemetry.home()
            home = not math.isnan(h.latitude_deg) and not (h.latitude_deg == 0 and h.longitude_deg == 0)
        except Exception:       # no telemetry from the system yet
            home = False
        return Readiness(fix=home, home=home, prearm=None)

    def ask(self, state) -> None:
        """MAVSDK requests HOME_POSITION itself: nothing to send."""

    def armed(self) -> bool | None:
        """MAVSDK telemetry's armed state (None: not known)."""
        try:
            return bool(self.telemetry.armed())
        except Exception:       # MAVSDK raises while it has no telemetry from the system yet
            return None

    def params(self, names: tuple[str, ...], optional: tuple[str, ...] = ()) -> dict[str, float | None]:
        """Parameter values through MAVSDK's param plugin; an `optional` one it lacks is None."""
        from mavsdk.plugins.param import Param

        plugin = Param(self.system)
        out: dict[str, float | None] = {}
        for n in (*names, *optional):
            try:
                out[n] = float(plugin.get_param_float(n))
            except Exception as exc:     # ParamError: name unknown / wrong type / timeout
                if n in optional:
                    out[n] = None
                    continue
                raise PrecheckError(f"sysid {self.sysid}: parameter {n} not read ({exc})") from None
        return out

    def _raise(self, exc, operation: str):
        name = exc.result.name
        if name == "TIMEOUT":
            raise MissionTimeoutError(self.sysid, operation, "the vehicle (MAVSDK MissionRaw TIMEOUT)",
                                      6, 0.5) from None
        if name in _MAVSDK_TO_ACK:
            raise MissionAckError(self.sysid, operation, _MAVSDK_TO_ACK[name]) from None
        raise LinkError(f"sysid {self.sysid}: mission {operation} failed: MAVSDK MissionRaw {name}") from None

    def upload(self, items: list[MissionItem], progress: Progress | None = None) -> UploadResult:
        from mavsdk.plugins.mission_raw import MissionItem as MsdkItem, MissionRawError

        if not items:
            self.clear()
            return UploadResult(0, True, 0, 0.0)
        # MAVSDK checks client-side that exactly one item is current
        cur = [i for i, it in enumerate(items) if it.current]
        first_current = cur[0] if cur else 0
        msdk = [MsdkItem(seq=i, frame=it.frame, command=it.command, current=int(i == first_current),
                         autocontinue=it.autocontinue, param1=it.param1, param2=it.param2,
                         param3=it.param3, param4=it.param4, x=it.x, y=it.y, z=it.z,
                         mission_type=it.mission_type) for i, it in enumerate(items)]
        t0 = time.monotonic()
        try:
            self.mission.upload_mission(msdk)
        except MissionRawError as exc:
            self._raise(exc, "upload")
        if progress:
            progress(len(items), len(items))
        return UploadResult(len(items), True, 0, time.monotonic() - t0)

    def download(self, progress: Progress | None = None) -> list[MissionItem]:
        from mavsdk.plugins.mission_raw import MissionRawError

        try:
            got = self.mission.download_mission()
        except MissionRawError as exc:
            if exc.result.name == "NO_MISSION_AVAILABLE":
                return []
            self._raise(exc, "download")
        out = [MissionItem(seq=g.seq, frame=g.frame, command=g.command, current=g.current,
                           autocontinue=g.autocontinue, param1=g.param1, param2=g.param2,
                           param3=g.param3, param4=g.param4, x=g.x, y=g.y, z=g.z,
                           mission_type=g.mission_type) for g in got]
        if progress:
            progress(len(out), len(out))
        return out

    def clear(self) -> None:
        from mavsdk.plugins.mission_raw import MissionRawError

        try:
            self.mission.clear_mission()
        except MissionRawError as exc:
            self._raise(exc, "clear")


_mavsdk_log = logging.getLogger("convoy_mav.link.mavsdk")
_mavsdk_log_routed = False


def _route_mavsdk_log() -> None:
    """Send libmavsdk's own log (debug lines on stdout by default) to Python logging, once:
    debug and info stay out of the user's terminal, warnings and errors still show."""
    global _mavsdk_log_routed
    if _mavsdk_log_routed:
        return
    from mavsdk.logging import LogLevel, log_subscribe

    levels = {LogLevel.DEBUG: logging.DEBUG, LogLevel.INFO: logging.INFO,
              LogLevel.WARN: logging.WARNING, LogLevel.ERROR: logging.ERROR}

    def handler(level, message, _file, _line) -> bool:
        _mavsdk_log.log(levels.get(level, logging.INFO), "MAVSDK: %s", message)
        return True         # handled: suppress libmavsdk's default printing

    log_subscribe(handler)
    _mavsdk_log_routed = True


class MavsdkBackend:
    """MAVSDK 4.x (ctypes) as a ground station 255/190. No MAVLink signing (MAVSDK has none)."""

    name = "mavsdk"

    def __init__(self, endpoints: Iterable[str], *, signing_key: bytes | None = None,
                 timeouts: Timeouts = Timeouts()):
        if signing_key is not None:
            raise SigningError("--signing-key needs --backend pymavlink: MAVSDK has no MAVLink 2 "
                               "signing support (MAVSDK issue #1060)")
        from mavsdk import Configuration, Mavsdk

        _route_mavsdk_log()
        urls = []
        for ep in endpoints:
            u = parse_endpoint(ep).mavsdk_url
            if u not in urls:
                urls.append(u)
        if not urls:
            raise LinkError("--connect: no connection given; expected at least one")
        self.where = ", ".join(urls)
        self._lock = threading.Lock()
        self.mavsdk = Mavsdk(Configuration.create_manual(GCS_SYSID, GCS_COMPID, True))
        try:
            for u in urls:
                res = self.mavsdk.add_any_connection(u)
                if int(res) != 0:       # ConnectionResult.SUCCESS
                    raise LinkError(f"--connect {u!r}: MAVSDK cannot open it ({getattr(res, 'name', res)})")
        except BaseException:
            self.mavsdk.destroy()
            raise
        self._vehicles: dict[int, MavsdkVehicle] = {}

    def close(self) -> None:
        self.mavsdk.destroy()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _systems(self) -> dict[int, object]:
        return {s.get_system_id(): s for s in self.mavsdk.get_systems() if s.has_autopilot()}

    def discover(self, timeout_s: float = 3.0) -> list[int]:
        deadline = time.monotonic() + timeout_s
        seen: dict[int, object] = {}
        while time.monotonic() < deadline:
            seen = self._systems()
            time.sleep(0.1)
        return sorted(seen)

    def vehicles(self, sysids: Iterable[int], timeout_s: float = 5.0) -> dict[int, MavsdkVehicle]:
        want = sorted(set(sysids))
        deadline = time.monotonic() + timeout_s
        systems = self._systems()
        while not set(want) <= set(systems) and time.monotonic() < deadline:
            time.sleep(0.1)
            systems = self._systems()
        missing = [s for s in want if s not in systems]
        if missing:
            raise VehicleNotFoundError(f"no HEARTBEAT from sysid {', '.join(map(str, missing))} within "
                                       f"{timeout_s:g} s on {self.where} (MAVSDK heard: "
                                       f"{', '.join(map(str, sorted(systems))) or 'none'})")
        # MAVSDK reports UNKNOWN, then GENERIC, for a moment after a system appears before it
        # settles on ARDUPILOT/PX4; until then it ignores an ArduPilot's legacy MISSION_REQUESTs
        settle = min(deadline, time.monotonic() + 3.0)
        while time.monotonic() < settle and any(
                systems[s].autopilot_type().name in ("UNKNOWN", "GENERIC") for s in want):
            time.sleep(0.05)
        out = {}
        for s in want:
            if s not in self._vehicles:
                self._vehicles[s] = MavsdkVehicle(self, systems[s], s)
            out[s] = self._vehicles[s]
        return out


def open_backend(name: str, endpoints: Iterable[str], *, signing_key: bytes | None = None,
                 timeouts: Timeouts = Timeouts()):
    if name == "pymavlink":
        return PymavlinkBackend(endpoints, signing_key=signing_key, timeouts=timeouts)
    if name == "mavsdk":
        return MavsdkBackend(endpoints, signing_key=signing_key, timeouts=timeouts)
    raise LinkError(f"--backend {name!r}: expected one of {', '.join(BACKENDS)}")
