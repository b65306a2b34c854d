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


@dataclass(frozen=True)
class Readiness:
    fix: bool                 # GPS_RAW_INT fix_type >= 3
    home: bool                # HOME_POSITION received
    prearm: bool | None       # SYS_STATUS pre-arm bit healthy; None: the vehicle does not report it
    prearm_text: str = ""     # the vehicle's last "PreArm: ..." STATUSTEXT

    @property
    def ready(self) -> bool:
        return self.fix and self.home and self.prearm is not False

    def waiting_for(self) -> str:
        """What is missing, as a status line fragment ('' when ready)."""
        if not self.fix:
            return "waiting for a GPS fix (no home position yet)" if not self.home else "waiting for a GPS fix"
        if not self.home:
            return "waiting for a home position"
        if self.prearm is False:
            return "waiting for pre-arm checks" + (f" ({self.prearm_text})" if self.prearm_text else "")
        return ""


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
    return Readiness(fix, home, prearm, t)


def wait_ready(vehicles: dict[str, tuple], *, timeout_s: float = 180.0, out=None,
               request_period_s: float = 2.0, poll_s: float = 0.1) -> dict[str, Readiness]:
    """Wait until every vehicle is ready to arm. `vehicles`: name -> (link, sysid, compid).

    Asks for HOME_POSITION (MAV_CMD_REQUEST_MESSAGE 242) until it comes; prints one line per
    vehicle whenever what it waits for changes; raises PrecheckError naming each vehicle still
    not ready after `timeout_s` (wall seconds) and what it waits for."""
    last_said: dict[str, str] = {}
    last_req: dict[str, float] = {}
    deadline = time.monotonic() + timeout_s
    while True:
        states = {name: readiness(link, sysid) for name, (link, sysid, _c) in vehicles.items()}
        now = time.monotonic()
        for name, (link, sysid, compid) in vehicles.items():
            s = states[name]
            if not s.home and now - last_req.get(name, -1e9) >= request_period_s:
                last_req[name] = now
                link.send(lambda mav, sysid=sysid, compid=compid: mav.command_long_send(
                    sysid, compid, MAV_CMD_REQUEST_MESSAGE, 0, MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0))
            said = s.waiting_for() or "ready to arm"
            if out is not None and said != last_said.get(name):
                print(f"{name}: {said}", file=out, flush=True)
            last_said[name] = said
        if all(s.ready for s in states.values()):
            return states
        if now >= deadline:
            raise PrecheckError("; ".join(f"{n}: not ready to arm after {timeout_s:g} s, {s.waiting_for()}"
                                          for n, s in states.items() if not s.ready))
        time.sleep(poll_s)
