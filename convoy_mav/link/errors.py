"""Typed errors of the ground side of MAVLink. Each message is one line naming the vehicle,
the MAVLink message or code, and what was expected."""

from __future__ import annotations

from convoy_mav.errors import LinkError

# MAV_MISSION_RESULT (common.xml), names for messages without importing a dialect here
MISSION_RESULT_NAMES = {
    0: "MAV_MISSION_ACCEPTED", 1: "MAV_MISSION_ERROR", 2: "MAV_MISSION_UNSUPPORTED_FRAME",
    3: "MAV_MISSION_UNSUPPORTED", 4: "MAV_MISSION_NO_SPACE", 5: "MAV_MISSION_INVALID",
    6: "MAV_MISSION_INVALID_PARAM1", 7: "MAV_MISSION_INVALID_PARAM2", 8: "MAV_MISSION_INVALID_PARAM3",
    9: "MAV_MISSION_INVALID_PARAM4", 10: "MAV_MISSION_INVALID_PARAM5_X",
    11: "MAV_MISSION_INVALID_PARAM6_Y", 12: "MAV_MISSION_INVALID_PARAM7",
    13: "MAV_MISSION_INVALID_SEQUENCE", 14: "MAV_MISSION_DENIED", 15: "MAV_MISSION_OPERATION_CANCELLED",
}

_MISSION_RESULT_HINTS = {
    1: "generic error on the vehicle",
    2: "the vehicle does not accept an item's frame",
    3: "the vehicle does not support an item's command",
    4: "the mission has more items than the vehicle can store",
    5: "an item is invalid",
    13: "items arrived out of order",
    14: "the vehicle refused (busy with another transfer, or armed/in a mode that forbids it)",
    15: "the vehicle cancelled the transfer (it timed out waiting for the ground station)",
}


class MissionAckError(LinkError):
    """The vehicle answered a mission transfer with a MISSION_ACK other than ACCEPTED."""

    def __init__(self, sysid: int, operation: str, code: int, seq: int | None = None):
        self.sysid = sysid
        self.operation = operation
        self.code = code
        self.seq = seq
        name = MISSION_RESULT_NAMES.get(code, f"unknown MAV_MISSION_RESULT {code}")
        hint = _MISSION_RESULT_HINTS.get(code)
        if 6 <= code <= 12:
            hint = f"item {seq if seq is not None else '?'} has a value the vehicle rejects"
        where = f" after item {seq}" if seq is not None and seq >= 0 else ""
        super().__init__(f"sysid {sysid}: mission {operation} refused{where}: MISSION_ACK {name} "
                         f"({code}){': ' + hint if hint else ''}")


class MissionTimeoutError(LinkError):
    """A mission transfer got no answer within its retries."""

    def __init__(self, sysid: int, operation: str, waiting_for: str, tries: int, timeout_s: float):
        self.sysid = sysid
        self.operation = operation
        self.waiting_for = waiting_for
        super().__init__(f"sysid {sysid}: mission {operation} timed out waiting for {waiting_for} "
                         f"({tries} tries of {timeout_s:g} s)")


class VehicleNotFoundError(LinkError):
    """No HEARTBEAT from an expected system id."""


class SigningError(LinkError):
    """A bad --signing-key, or packets from the vehicle that fail signature checks."""


class PrecheckError(LinkError):
    """A check before upload failed (dialect, home distance, system-id mapping, parameters).
    Every reason found is in `reasons`, one per aircraft and reason (ConvoyMavError)."""


class CommandError(LinkError):
    """A COMMAND_LONG / COMMAND_INT was refused or got no COMMAND_ACK."""

    def __init__(self, sysid: int, command: str, result: int | None, note: str = ""):
        self.sysid = sysid
        self.command = command
        self.result = result
        names = {1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED",
                 5: "IN_PROGRESS", 6: "CANCELLED"}
        what = ("no COMMAND_ACK" if result is None
                else f"COMMAND_ACK MAV_RESULT_{names.get(result, result)} ({result})")
        super().__init__(f"sysid {sysid}: {command} failed: {what}{'; ' + note if note else ''}")
