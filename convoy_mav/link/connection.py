"""Ground-station links: pymavlink connections with a GCS identity, a heartbeat, and routing.

A `Link` owns one pymavlink connection (`udpin:`, `udpout:`, `tcp:`, `tcpin:`, or a serial
`DEVICE[,BAUD]`), a reader thread and a 1 Hz GCS HEARTBEAT thread. Messages are routed to
`Inbox`es that select by source system AND component and by message type; a message whose
target_system/target_component names someone else is never delivered. Several vehicles behind
one link (a router, a shared radio) each get their own traffic.

`GroundStation` holds several links and finds which link each system id is on.
"""

from __future__ import annotations

import os
import queue
import re
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

os.environ.setdefault("MAVLINK20", "1")     # mission_type and signing need MAVLink 2
from pymavlink import mavutil  # noqa: E402

if mavutil.mavlink.WIRE_PROTOCOL_VERSION != "2.0":   # imported earlier without MAVLINK20
    os.environ["MAVLINK20"] = "1"
    mavutil.set_dialect(mavutil.current_dialect)

from convoy_mav.link import px4_events  # noqa: E402
from convoy_mav.link.errors import SigningError, VehicleNotFoundError  # noqa: E402
from convoy_mav.errors import LinkError  # noqa: E402

GCS_SYSID = 255
WORDS_KEPT = 50             # STATUSTEXT / EVENT texts remembered per vehicle
GCS_COMPID = 190                      # MAV_COMP_ID_MISSIONPLANNER, what GCSs use
MAV_TYPE_GCS = 6
MAV_COMP_ID_AUTOPILOT1 = 1
MAV_CMD_REQUEST_MESSAGE = 512
MSG_ID_HEARTBEAT = 0
HEARTBEAT_ASK_S = 0.2                 # seconds between asks for the HEARTBEAT of a sysid not heard
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
AUTOPILOT_NAMES = {0: "generic", 3: "ardupilot", 8: "invalid", 12: "px4"}
DIALECT_AUTOPILOT = {"ardupilot": MAV_AUTOPILOT_ARDUPILOTMEGA, "px4": MAV_AUTOPILOT_PX4}

_URL_FORMS = ("udpin:HOST:PORT, udpout:HOST:PORT, udp:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT "
              "or a serial DEVICE[,BAUD]")
_NET = re.compile(r"^(udpin|udpout|udp|udpbcast|tcp|tcpin):([^:]+):(\d{1,5})$")


@dataclass(frozen=True)
class Endpoint:
    """A parsed --connect string."""

    kind: str          # udpin / udpout / udp / tcp / tcpin / serial
    address: str       # HOST:PORT, or the serial device
    baud: int = 57600

    @property
    def url(self) -> str:
        return self.address if self.kind == "serial" else f"{self.kind}:{self.address}"

    @property
    def mavsdk_url(self) -> str:
        """The same endpoint as MAVSDK spells it."""
        if self.kind == "serial":
            return f"serial://{self.address}:{self.baud}"
        kind = {"udp": "udpin", "tcp": "tcpout"}.get(self.kind, self.kind)
        return f"{kind}://{self.address}"


def parse_endpoint(text: str) -> Endpoint:
    """Validate a connection string as pymavlink writes it; raise LinkError naming it if not."""
    text = (text or "").strip()
    m = _NET.match(text)
    if m:
        port = int(m.group(3))
        if not 0 < port < 65536:
            raise LinkError(f"--connect {text!r}: port {port} out of range 1..65535")
        return Endpoint(m.group(1), f"{m.group(2)}:{port}")
    if text.startswith("/dev/") or re.match(r"^COM\d+", text):
        dev, _, baud = text.partition(",")
        if baud and not baud.isdigit():
            raise LinkError(f"--connect {text!r}: baud {baud!r} is not a number")
        return Endpoint("serial", dev, int(baud) if baud else 57600)
    raise LinkError(f"--connect {text!r}: not a connection string; expected {_URL_FORMS}")


@dataclass(frozen=True)
class VehicleInfo:
    """What a vehicle's HEARTBEAT says about it."""

    sysid: int
    compid: int
    autopilot: int
    mav_type: int
    base_mode: int
    custom_mode: int
    system_status: int
    signed: bool = False       # the HEARTBEAT carried a MAVLink 2 signature

    @property
    def autopilot_name(self) -> str:
        return AUTOPILOT_NAMES.get(self.autopilot, f"autopilot {self.autopilot}")

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & 128)       # MAV_MODE_FLAG_SAFETY_ARMED


def _is_signed(msg) -> bool:
    """The packet carried a signature (incompat flag 0x01), whether or not we can check it."""
    hdr = getattr(msg, "_header", None)
    return bool(getattr(hdr, "incompat_flags", 0) & 0x01) or bool(msg.get_signed())


class Inbox:
    """Messages for one (system, component) of the types asked for, in arrival order."""

    def __init__(self, sysid: int, compid: int | None, types: Iterable[str],
                 me: tuple[int, int] = (GCS_SYSID, GCS_COMPID)):
        self.sysid = sysid
        self.compid = compid
        self.types = frozenset(types)
        self.me = me                     # this ground station's (sysid, compid)
        self._q: queue.Queue = queue.Queue()

    def offer(self, msg) -> None:
        if msg.get_type() not in self.types or msg.get_srcSystem() != self.sysid:
            return
        if self.compid is not None and msg.get_srcComponent() != self.compid:
            return
        # a message addressed to another ground station or component is not ours
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        if ts not in (0, self.me[0]) or tc not in (0, self.me[1]):
            return
        self._q.put(msg)

    def get(self, timeout_s: float):
        """The next message, or None after `timeout_s`."""
        try:
            return self._q.get(timeout=max(0.0, timeout_s))
        except queue.Empty:
            return None


class Link:
    """One MAVLink connection as a ground station (sysid 255, compid 190)."""

    def __init__(self, endpoint: str | Endpoint, *, signing_key: bytes | None = None,
                 heartbeat_hz: float = 1.0, sysid: int = GCS_SYSID, compid: int = GCS_COMPID,
                 on_message: Callable | None = None):
        """on_message(msg): called from the reader thread with every message received
        (e.g. a telemetry recorder); it must be quick and must not raise."""
        self.on_message = on_message
        self.endpoint = endpoint if isinstance(endpoint, Endpoint) else parse_endpoint(endpoint)
        self.sysid = sysid
        self.compid = compid
        try:
            if self.endpoint.kind == "serial":
                self.conn = mavutil.mavlink_connection(self.endpoint.address, baud=self.endpoint.baud,
                                                       source_system=sysid, source_component=compid)
            else:
                self.conn = mavutil.mavlink_connection(self.endpoint.url, source_system=sysid,
                                                       source_component=compid, retries=2)
        except (OSError, Exception) as exc:   # pymavlink raises bare Exceptions for some failures
            raise LinkError(f"--connect {self.endpoint.url!r}: cannot open: {exc}") from None
        self._peer_closed = False
        if isinstance(self.conn, mavutil.mavtcp):
            # pymavlink prints "EOF on TCP socket" on stdout at every read of a closed peer (a SITL
            # killed: hundreds of lines); closed quietly here, reconnected at the next read
            self.conn.handle_eof = self._tcp_eof
        if signing_key is not None:
            if len(signing_key) != 32:
                raise SigningError(f"signing key is {len(signing_key)} bytes; expected 32")
            self.conn.setup_signing(signing_key, sign_outgoing=True, allow_unsigned_callback=None)
        self.signing = signing_key is not None
        self._send_lock = threading.Lock()
        self._inbox_lock = threading.Lock()
        self._inboxes: list[Inbox] = []
        self._latest: dict[tuple[int, str], tuple[object, float]] = {}
        # the vehicles' own words (STATUSTEXT, PX4 EVENT): sysid -> [(monotonic s, severity, text)]
        self._words: dict[int, deque] = {}
        self._text_parts: dict[int, tuple[int, list[str], int]] = {}   # sysid -> (id, chunks, severity)
        self._vehicles: dict[int, VehicleInfo] = {}
        self._heard = threading.Condition()
        self.bad_signatures = 0
        self.received = 0
        self.sent = 0
        self._stop = threading.Event()
        self._reader = threading.Thread(target=self._read_loop, daemon=True,
                                        name=f"mav-rx {self.endpoint.url}")
        self._beater = threading.Thread(target=self._heartbeat_loop, args=(heartbeat_hz,), daemon=True,
                                        name=f"mav-hb {self.endpoint.url}")
        self._reader.start()
        self._beater.start()

    def _tcp_eof(self) -> None:
        self._peer_closed = True
        try:
            self.conn.port.close()      # reads and writes now fail with OSError, quietly
        except OSError:
            pass
        raise OSError("the vehicle closed the TCP connection")

    # -- lifecycle --------------------------------------------------------------------------
    def close(self) -> None:
        self._stop.set()
        for t in (self._beater, self._reader):
            if t.is_alive() and t is not threading.current_thread():
                t.join(timeout=2.0)
        try:
            self.conn.close()
        except Exception:
            pass

    def __enter__(self) -> "Link":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- sending ----------------------------------------------------------------------------
    def send(self, build: Callable) -> None:
        """Send one message: `build(mav)` calls a pymavlink `*_send` on the MAVLink object."""
        with self._send_lock:
            if self._stop.is_set():
                return
            try:
                build(self.conn.mav)
                self.sent += 1
            except OSError:
                pass           # a UDP peer not there yet; the protocol retries
            except RuntimeError:
                # pymavlink's udpin writes to every peer it has heard by iterating a set the
                # reader thread adds to (a PX4 fleet on one port): this one send is lost, as on
                # a radio; the protocol retries, and the heartbeat thread must not die of it
                pass

    def _heartbeat_loop(self, hz: float) -> None:
        period = 1.0 / hz
        while not self._stop.is_set():
            self.send(lambda mav: mav.heartbeat_send(MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0, 4))
            self._stop.wait(period)

    # -- receiving --------------------------------------------------------------------------
    def _read_loop(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.05)
            except (OSError, ValueError):
                if self._stop.is_set():
                    return
                time.sleep(0.5 if self._peer_closed else 0.05)     # a closed TCP peer: no spinning
                continue
            except Exception:   # pymavlink raises bare Exceptions on some corrupt input
                continue
            if msg is not None:
                self._dispatch(msg)

    def _say(self, sysid: int, severity: int, text: str) -> None:
        text = text.replace("\t", " ").strip()
        if text:
            self._words.setdefault(sysid, deque(maxlen=WORDS_KEPT)).append((time.monotonic(), severity, text))

    def _statustext(self, msg) -> None:
        """Join PX4's chunked STATUSTEXTs (same id, chunk_seq counting up, the last chunk shorter
        than 50 bytes); id 0 is a text of its own."""
        src = msg.get_srcSystem()
        text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
        tid, seq = getattr(msg, "id", 0) or 0, getattr(msg, "chunk_seq", 0) or 0
        pending = self._text_parts.pop(src, None)
        if pending is not None and (tid != pending[0] or seq == 0):
            self._say(src, pending[2], "".join(pending[1]))      # an unfinished one: say what came
            pending = None
        if tid == 0:
            self._say(src, msg.severity, text)
            return
        parts = (pending[1] if pending else []) + [text]
        if len(msg.text.rstrip("\x00") if isinstance(msg.text, str) else msg.text) < 50:
            self._say(src, msg.severity, "".join(parts))
        else:
            self._text_parts[src] = (tid, parts, msg.severity)

    def words(self, sysid: int, since_s: float | None = None, max_severity: int = 4) -> list[str]:
        """What vehicle `sysid` said (STATUSTEXT, PX4 EVENT) at severity max_severity or worse
        (0 emergency .. 4 warning .. 7 debug), oldest first; since_s: monotonic time."""
        pending = self._text_parts.get(sysid)
        out = [t for (at, sev, t) in list(self._words.get(sysid, ()))
               if sev <= max_severity and (since_s is None or at >= since_s)]
        if pending is not None and pending[2] <= max_severity:
            out.append("".join(pending[1]).strip())
        # PX4 says many things twice (STATUSTEXT and EVENT): each text once, in first-said order
        return list(dict.fromkeys(out))

    def _dispatch(self, msg) -> None:
        mtype = msg.get_type()
        if mtype == "UNKNOWN_410":          # PX4 EVENT (pymavlink 2.4 has no definition)
            buf = bytes(getattr(msg, "data", b"") or b"")
            if len(buf) > 10 and buf[0] == 0xFD:
                ev = px4_events.decode(buf[10:10 + buf[1]])
                if ev is not None:
                    self._say(buf[5], ev[0], ev[1])
            if self.on_message is not None:
                try:
                    self.on_message(msg)
                except Exception:
                    pass
            return
        if mtype == "STATUSTEXT":
            try:
                self._statustext(msg)
            except Exception:       # a malformed text must not stop the reader thread
                pass
        if mtype == "BAD_DATA":
            if "signature" in str(getattr(msg, "reason", "")).lower():
                self.bad_signatures += 1
            return
        self.received += 1
        if self.on_message is not None:
            try:
                self.on_message(msg)
            except Exception:       # a broken recorder must not stop the link's reader thread
                pass
        now = time.monotonic()
        src = msg.get_srcSystem()
        self._latest[(src, mtype)] = (msg, now)
        if mtype == "HEARTBEAT" and msg.type != MAV_TYPE_GCS and msg.autopilot != MAV_AUTOPILOT_INVALID:
            info = VehicleInfo(src, msg.get_srcComponent(), msg.autopilot, msg.type, msg.base_mode,
                               msg.custom_mode, msg.system_status, _is_signed(msg))
            with self._heard:
                self._vehicles[src] = info
                self._heard.notify_all()
        with self._inbox_lock:
            boxes = list(self._inboxes)
        for box in boxes:
            box.offer(msg)

    @contextmanager
    def subscribe(self, sysid: int, compid: int | None, types: Iterable[str]) -> Iterator[Inbox]:
        box = Inbox(sysid, compid, types, me=(self.sysid, self.compid))
        with self._inbox_lock:
            self._inboxes.append(box)
        try:
            yield box
        finally:
            with self._inbox_lock:
                self._inboxes.remove(box)

    def latest(self, sysid: int, mtype: str, max_age_s: float | None = None):
        """The last `mtype` message from `sysid` (None if never, or older than max_age_s)."""
        entry = self._latest.get((sysid, mtype))
        if entry is None:
            return None
        msg, t = entry
        if max_age_s is not None and time.monotonic() - t > max_age_s:
            return None
        return msg

    def latest_time(self, sysid: int, mtype: str) -> float | None:
        entry = self._latest.get((sysid, mtype))
        return entry[1] if entry else None

    def vehicles(self) -> dict[int, VehicleInfo]:
        with self._heard:
            return dict(self._vehicles)

    def wait_vehicles(self, count: int | None = None, sysids: Iterable[int] = (),
                      timeout_s: float = 5.0) -> dict[int, VehicleInfo]:
        """Wait until the given sysids (or `count` vehicles) have sent a HEARTBEAT."""
        want = set(sysids)
        deadline = time.monotonic() + timeout_s
        with self._heard:
            while True:
                have = set(self._vehicles)
                if want and want <= have and (count is None or len(have) >= count):
                    break
                if not want and count is not None and len(have) >= count:
                    break
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._heard.wait(min(left, 0.1))
            return dict(self._vehicles)


class GroundStation:
    """Several links; finds the link each vehicle is heard on. A context manager."""

    def __init__(self, endpoints: Iterable[str], *, signing_key: bytes | None = None,
                 on_message: Callable | None = None):
        self.links: list[Link] = []
        try:
            seen = set()
            for ep in endpoints:
                e = parse_endpoint(ep)
                if e.url in seen:          # shared mode: one link, several systems behind it
                    continue
                seen.add(e.url)
                self.links.append(Link(e, signing_key=signing_key, on_message=on_message))
        except BaseException:
            self.close()
            raise
        if not self.links:
            raise LinkError("--connect: no connection given; expected at least one")

    def close(self) -> None:
        # every reader wakes within its 50 ms receive timeout: stop them all, then join, so
        # closing 20 links takes one timeout, not 20 (a second at the end of every command)
        for link in self.links:
            link._stop.set()
        for link in self.links:
            link.close()

    def __enter__(self) -> "GroundStation":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def vehicles(self) -> dict[int, tuple[Link, VehicleInfo]]:
        out: dict[int, tuple[Link, VehicleInfo]] = {}
        for link in self.links:
            for sysid, info in link.vehicles().items():
                out.setdefault(sysid, (link, info))
        return out

    def discover(self, sysids: Iterable[int] = (), count: int | None = None,
                 timeout_s: float = 5.0) -> dict[int, tuple[Link, VehicleInfo]]:
        """Wait for heartbeats from `sysids` (or `count` vehicles) on any link. A sysid not
        heard yet is asked for its HEARTBEAT (MAV_CMD_REQUEST_MESSAGE 0, which ArduPilot and the
        fake vehicles answer at once) every HEARTBEAT_ASK_S: a vehicle's own heartbeat comes
        once a second, so waiting for it costs up to a second per command."""
        want = set(sysids)
        deadline = time.monotonic() + timeout_s
        asked = -1e9
        while True:
            have = self.vehicles()
            if want and want <= set(have) and (count is None or len(have) >= count):
                return have
            if not want and count is not None and len(have) >= count:
                return have
            now = time.monotonic()
            if now >= deadline:
                return have
            if want and now - asked >= HEARTBEAT_ASK_S:
                asked = now
                for link in self.links:
                    for s in sorted(want - set(have)):
                        link.send(lambda mav, s=s: mav.command_long_send(
                            s, MAV_COMP_ID_AUTOPILOT1, MAV_CMD_REQUEST_MESSAGE, 0, MSG_ID_HEARTBEAT,
                            0, 0, 0, 0, 0, 0))
            time.sleep(0.01)

    def require(self, sysids: Iterable[int], timeout_s: float = 5.0) -> dict[int, tuple[Link, VehicleInfo]]:
        """Like discover, but a LinkError naming each silent sysid (and a signing hint)."""
        want = sorted(set(sysids))
        have = self.discover(want, timeout_s=timeout_s)
        missing = [s for s in want if s not in have]
        if missing:
            bad = sum(link.bad_signatures for link in self.links)
            if bad:
                raise SigningError(
                    f"no HEARTBEAT from sysid {', '.join(map(str, missing))}: {bad} packets failed the "
                    f"MAVLink 2 signature check; --signing-key does not match the vehicle's key")
            heard = ", ".join(str(s) for s in sorted(have)) or "none"
            raise VehicleNotFoundError(
                f"no HEARTBEAT from sysid {', '.join(map(str, missing))} within {timeout_s:g} s "
                f"on {', '.join(l.endpoint.url for l in self.links)} (heard: {heard})")
        return {s: have[s] for s in want}
