"""MAVLink-level start primitives: arm, mode switch, MISSION_START, change speed, set the
current mission item, and the vehicle clock. The schedule, measuring the flown circle,
correcting it and phase keeping are `convoy_mav.control` (which uses these; this module never
imports it).

Start actions:
- ArduPlane: MAV_CMD_DO_SET_MODE AUTO (custom mode 10) before T0 for all (it waits on the
  ground), then MAV_CMD_COMPONENT_ARM_DISARM at its start time: armed in AUTO it runs the
  mission from item 1 (takeoff). One already armed and flying is switched to AUTO then.
- PX4: arm if disarmed, then MAV_CMD_MISSION_START (300), which switches to AUTO.MISSION.
- Restarting the item being flown (after it was rewritten): MAV_CMD_DO_SET_MISSION_CURRENT
  (224), acknowledged, unlike MISSION_SET_CURRENT whose only answer (a MISSION_CURRENT with that
  seq) is indistinguishable from the stream when the item is already current. ArduPilot
  (AP_Mission::set_current_cmd) stops and restarts the nav command, so a rewritten loiter is
  read again; until then `replace_cmd` "will have no effect".

Time: everything runs in VEHICLE time, read from the vehicles' own `time_boot_ms` (SYSTEM_TIME,
GLOBAL_POSITION_INT, ...), so a fake fleet sped up X times and real aircraft are driven by the
same code (`VehicleClock`; `time_scale` overrides the estimate).

Retransmission: command timeouts are wall seconds, the schedule is vehicle seconds. On a fleet
running X times faster than wall time a 1 s retry after a lost COMMAND_LONG is X vehicle seconds
(a lost arming at 25x started an aircraft 26 s, most of a lap, late); so once the vehicle clock
rate is measured the command timeout is divided by it (`scaled_timeouts`); at 1x nothing changes.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Protocol

from convoy_mav.errors import ConvoyMavError
from convoy_mav.link.connection import Link, VehicleInfo
from convoy_mav.link.errors import CommandError
from convoy_mav.link.protocol import MissionClient, Timeouts

MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_MISSION_START = 300
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_DO_SET_MISSION_CURRENT = 224
ARDUPLANE_MANUAL = 0
ARDUPLANE_AUTO = 10
START_MODES = ("scheduled", "common", "crew")   # crew: the ground crew arms and launches; start watches
PX4_AUTO_MISSION = (4 << 16) | (4 << 24)     # main mode AUTO, sub mode MISSION


def mode_name(autopilot: str, custom_mode: int) -> str:
    """A HEARTBEAT custom_mode by the autopilot's name for it (pymavlink's tables)."""
    from pymavlink import mavutil

    if autopilot == "ardupilot":
        return mavutil.mode_mapping_apm.get(custom_mode, f"custom mode {custom_mode}")
    return mavutil.interpret_px4_mode(0, custom_mode)
_TIME_MSGS = ("SYSTEM_TIME", "GLOBAL_POSITION_INT", "ATTITUDE", "LOCAL_POSITION_NED")


class Aircraft(Protocol):
    """What the start primitives need of an aircraft (control.schedule.AircraftTiming has it)."""

    autopilot: str              # "ardupilot" | "px4"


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
            # a second of VEHICLE time (the client's timeouts are scaled to a sped-up vehicle's
            # clock): a wall second was 25 s of a 25x fleet's, arming fake aircraft up to 23 s late
            time.sleep(max(0.02, min(1.0, client.t.command_timeout_s)))


def prepare_one(client: MissionClient, info: VehicleInfo, a: Aircraft) -> None:
    """Before T0: a disarmed ArduPlane is put in AUTO already (it waits on the ground), so that at
    its start time one command, the arming, starts it: one round trip less of timing error."""
    if a.autopilot == "ardupilot" and not info.armed:
        client.command(MAV_CMD_DO_SET_MODE, (1, ARDUPLANE_AUTO), "MAV_CMD_DO_SET_MODE AUTO")


def start_one(client: MissionClient, info: VehicleInfo, a: Aircraft, arm_timeout_s: float) -> None:
    """Start one aircraft's mission, as each autopilot expects."""
    if a.autopilot == "ardupilot":
        # ArduPlane: in AUTO (set by prepare_one), arming runs the mission from item 1 (takeoff);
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


def arm_in_place(client: MissionClient, info: VehicleInfo, a: Aircraft, arm_timeout_s: float) -> None:
    """Common start, before T0: arm normally without starting the mission. A disarmed ArduPlane
    left in AUTO would take off the moment it is armed, so it is put in MANUAL first (on the
    ground, throttle at idle, it just sits)."""
    if info.armed:
        return
    if a.autopilot == "ardupilot" and info.custom_mode == ARDUPLANE_AUTO:
        client.command(MAV_CMD_DO_SET_MODE, (1, ARDUPLANE_MANUAL), "MAV_CMD_DO_SET_MODE MANUAL")
    _arm(client, arm_timeout_s)


def switch_to_mission(client: MissionClient, a: Aircraft) -> None:
    """Common start, at T0: every armed aircraft into its mission, as an operator flicking each to
    AUTO would (ArduPlane: mode AUTO runs the mission from item 1; PX4: MISSION_START)."""
    if a.autopilot == "ardupilot":
        client.command(MAV_CMD_DO_SET_MODE, (1, ARDUPLANE_AUTO), "MAV_CMD_DO_SET_MODE AUTO")
    else:
        client.command(MAV_CMD_MISSION_START, (0, 0), "MAV_CMD_MISSION_START")


def all_at_once(names, fn: Callable[[str], None]) -> dict[str, str]:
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


def set_mission_current(client: MissionClient, seq: int, retries: int = 2) -> None:
    """Make item `seq` current and (re)start it (MAV_CMD_DO_SET_MISSION_CURRENT, acknowledged)."""
    client.command(MAV_CMD_DO_SET_MISSION_CURRENT, (seq, 0), "MAV_CMD_DO_SET_MISSION_CURRENT", retries=retries)


def scaled_timeouts(t: Timeouts, rate: float, floor_s: float = 0.05) -> Timeouts:
    """Command timeout in wall seconds worth the same VEHICLE time at `rate` (vehicle s per wall
    s); never below `floor_s` (a loopback round trip to a fake vehicle stays well under it)."""
    if rate <= 1.0:
        return t
    return replace(t, command_timeout_s=max(floor_s, t.command_timeout_s / rate))
