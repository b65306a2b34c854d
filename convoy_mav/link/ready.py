"""Waiting until vehicles are ready to arm: a GPS fix, a home position, pre-arm checks passing.

A vehicle that has just booted (a SITL, an aircraft just powered on) has none of these for a
while. A ground station waits, saying per vehicle what it waits for, in the vehicle's own words
where it gives them (its last "PreArm:" STATUSTEXT), and never force-arms: arming with the
checks bypassed also skips what the checks set up (ArduPlane takes its field elevation from the
EKF origin only while disarmed; force-armed before that origin exists it flies its loiters
unscaled for the whole flight).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from convoy_mav.link.errors import PrecheckError

MAV_SYS_STATUS_PREARM_CHECK = 0x10000000     # SYS_STATUS sensor bit: pre-arm checks (health = passing)
GPS_FIX_3D = 3
MAV_CMD_REQUEST_MESSAGE = 512
MSG_ID_HOME_POSITION = 242
MAV_CMD_GET_HOME_POSITION = 410              # older firmware's way to ask for HOME_POSITION
MSG_ID_GPS_RAW_INT = 24
FAST_ASK_S = 3.0            # seconds of asking every FAST_ASK_PERIOD_S (a lossy link loses some)...
FAST_ASK_PERIOD_S = 0.25
NEED = ("arm", "home")      # what wait_ready waits for: ready to arm, or a home position only


@dataclass(frozen=True)
class Readiness:
    fix: bool                 # GPS_RAW_INT fix_type >= 3
    home: bool                # HOME_POSITION received
    prearm: bool | None       # SYS_STATUS pre-arm bit healthy; None: the vehicle does not report it
    prearm_text: str = ""     # the vehicle's last "PreArm: ..." STATUSTEXT
    gps: bool | None = None   # a GPS_RAW_INT was heard (None: the backend does not say)

    @property
    def ready(self) -> bool:
        return self.fix and self.home and self.prearm is not False

    def ready_for(self, need: str) -> bool:
        return self.home if need == "home" else self.ready

    def waiting_for(self) -> str:
        """What is missing, as a status line fragment ('' when ready)."""
        if not self.fix:
            return "waiting for a GPS fix (no home position yet)" if not self.home else "waiting for a GPS fix"
        if not self.home:
            return "waiting for a home position"
        if self.prearm is False:
            return "waiting for pre-arm checks" + (f" ({self.prearm_text})" if self.prearm_text else "")
        return ""

    def gps_note(self) -> str:
        """Why a vehicle may have no home yet, as far as its GPS_RAW_INT tells."""
        if not self.gps:
            return "no HOME_POSITION answer yet"
        if not self.fix:
            return "no GPS fix yet"
        return "GPS has a fix; home not set yet"


def readiness(link, sysid: int) -> Readiness:
    """What `link` has heard from `sysid` so far (no I/O)."""
    gps = link.latest(sysid, "GPS_RAW_INT")
    fix = gps is not None and int(gps.fix_type) >= GPS_FIX_3D
    home = link.latest(sysid, "HOME_POSITION") is not None
    ss = link.latest(sysid, "SYS_STATUS")
    prearm = None
    if ss is not None and ss.onboard_control_sensors_present & MAV_SYS_STATUS_PREARM_CHECK:
        prearm = bool(ss.onboard_control_sensors_health & MAV_SYS_STATUS_PREARM_CHECK)
    text = link.latest(sysid, "STATUSTEXT")
    t = text.text if text is not None and str(text.text).startswith("PreArm") else ""
    return Readiness(fix, home, prearm, t, gps=gps is not None)


class LinkProbe:
    """One vehicle behind a pymavlink Link, as wait_ready sees it: what has been heard (no I/O),
    and asking for what a vehicle does not stream by itself."""

    def __init__(self, link, sysid: int, compid: int):
        self.link, self.sysid, self.compid = link, sysid, compid

    def readiness(self) -> Readiness:
        return readiness(self.link, self.sysid)

    def ask(self, state: Readiness) -> None:
        """Ask (no wait) for HOME_POSITION if it has none: MAV_CMD_REQUEST_MESSAGE 242, and
        MAV_CMD_GET_HOME_POSITION for older firmware; and for a GPS_RAW_INT if none was heard."""
        link, sysid, compid = self.link, self.sysid, self.compid
        if not state.home:
            link.send(lambda mav: mav.command_long_send(sysid, compid, MAV_CMD_REQUEST_MESSAGE, 0,
                                                        MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0))
            link.send(lambda mav: mav.command_long_send(sysid, compid, MAV_CMD_GET_HOME_POSITION, 0,
                                                        0, 0, 0, 0, 0, 0, 0))
        if not state.gps:
            link.send(lambda mav: mav.command_long_send(sysid, compid, MAV_CMD_REQUEST_MESSAGE, 0,
                                                        MSG_ID_GPS_RAW_INT, 0, 0, 0, 0, 0, 0))


def _arm_status(name: str, s: Readiness, _elapsed_s: float) -> str:
    return f"{name}: {s.waiting_for() or 'ready to arm'}"


def wait_ready(vehicles: dict, *, timeout_s: float = 180.0, out=None, need: str = "arm",
               status=None, raise_on_timeout: bool = True, request_period_s: float = 2.0,
               poll_s: float = 0.02) -> dict[str, Readiness]:
    """Wait until every vehicle is ready: to arm (need "arm": fix, home, pre-arm checks), or has a
    home position (need "home", what `upload` checks against the plan's launch). The one
    readiness wait of `upload` and `dryrun --connect`.

    `vehicles`: name -> (link, sysid, compid), or an object with readiness() and ask(state)
    (LinkProbe, the backends' vehicles). What a vehicle lacks is asked for every
    FAST_ASK_PERIOD_S for FAST_ASK_S, then every `request_period_s`. `status(name, state,
    elapsed_s)` gives the vehicle's status line (None: nothing to say); a line is printed to
    `out` whenever it changes (default: what it waits for, or "ready to arm"). After
    `timeout_s` (wall seconds) raises PrecheckError naming each vehicle still not ready and
    what it waits for, or with raise_on_timeout=False returns the states as they are."""
    if need not in NEED:
        raise ValueError(f"need: {need!r}; expected one of {NEED}")
    probes = {name: LinkProbe(*v) if isinstance(v, tuple) else v for name, v in vehicles.items()}
    status = status or _arm_status
    last_said: dict[str, str | None] = {}
    last_ask: dict[str, float] = {}
    t0 = time.monotonic()
    deadline = t0 + timeout_s
    while True:
        states = {name: p.readiness() for name, p in probes.items()}
        now = time.monotonic()
        for name, p in probes.items():
            s = states[name]
            period = FAST_ASK_PERIOD_S if now - t0 < FAST_ASK_S else request_period_s
            if not s.ready_for(need) and now - last_ask.get(name, -1e9) >= period:
                last_ask[name] = now
                p.ask(s)
            said = status(name, s, now - t0)
            if out is not None and said is not None and said != last_said.get(name):
                print(said, file=out, flush=True)
            last_said[name] = said if said is not None else last_said.get(name)
        if all(s.ready_for(need) for s in states.values()):
            return states
        if now >= deadline:
            if not raise_on_timeout:
                return states
            what = "not ready to arm" if need == "arm" else "no home position"
            raise PrecheckError("; ".join(f"{n}: {what} after {timeout_s:g} s, {s.waiting_for()}"
                                          for n, s in states.items() if not s.ready_for(need)))
        time.sleep(poll_s)
