"""Autopilot personalities: what a fake vehicle says on the wire to look like ArduPlane or PX4.

A personality is a frozen value: the HEARTBEAT autopilot type, the custom-mode numbers, and the
habits of the vehicle side of the mission protocol (which request message it sends, its
retry and give-up timers, whether an upload is atomic, what it answers when busy, which
commands and frames it refuses). Sources, checked with the project's search tools:

- ArduPlane mode numbers: ArduPlane/mode.h `enum Number` (MANUAL 0, CIRCLE 1, AUTO 10, RTL 11,
  LOITER 12, TAKEOFF 13, GUIDED 15). ArduPilot's mission protocol: GCS_MAVLink/
  MissionItemProtocol.cpp (legacy MISSION_REQUEST, NACK INVALID_SEQUENCE but stay open,
  re-request after 1000 ms, give up after 8000 ms with OPERATION_CANCELLED, DENIED to a second
  uploader), MissionItemProtocol_Waypoints.cpp (truncate to the new count on MISSION_COUNT,
  replace/append items as they arrive: not atomic).
- PX4 custom modes: px4_custom_mode.h (main mode in bits 16-23, sub mode in bits 24-31;
  MANUAL 1, AUTO 4 with sub modes LOITER 3, MISSION 4, RTL 5). PX4's mission protocol:
  src/modules/mavlink/mavlink_mission.cpp (REQUEST_INT, retry every 250 ms, idle after 5 s,
  out-of-sequence item silently ignored, busy answered with MAV_MISSION_ERROR, upload
  written to the inactive buffer and swapped in on completion, parse_mavlink_mission_item's
  command/frame lists).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

MAV_AUTOPILOT_ARDUPILOTMEGA = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA  # 3
MAV_AUTOPILOT_PX4 = mavlink.MAV_AUTOPILOT_PX4  # 12

MODE_NAMES = ("MANUAL", "AUTO", "GUIDED", "LOITER", "RTL")

# ArduPlane/mode.h
_ARDUPLANE_MODES = {"MANUAL": 0, "CIRCLE": 1, "AUTO": 10, "RTL": 11, "LOITER": 12,
                    "TAKEOFF": 13, "GUIDED": 15}

# px4_custom_mode.h
PX4_MAIN_MANUAL = 1
PX4_MAIN_AUTO = 4
PX4_SUB_AUTO_READY = 1
PX4_SUB_AUTO_TAKEOFF = 2
PX4_SUB_AUTO_LOITER = 3
PX4_SUB_AUTO_MISSION = 4
PX4_SUB_AUTO_RTL = 5


def px4_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """PX4's custom_mode word: main mode in byte 2, sub mode in byte 3 (px4_custom_mode.h union)."""
    return (main_mode << 16) | (sub_mode << 24)


# PX4 has no GUIDED: DO_REPOSITION puts it in AUTO_LOITER ("Hold"), which is what it reports.
_PX4_MODES = {"MANUAL": px4_custom_mode(PX4_MAIN_MANUAL),
              "AUTO": px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_MISSION),
              "LOITER": px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_LOITER),
              "GUIDED": px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_LOITER),
              "RTL": px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_RTL)}

# MAV_FRAME numbers
_F_GLOBAL, _F_MISSION, _F_REL, _F_GLOBAL_INT, _F_REL_INT = 0, 2, 3, 5, 6
_F_TERRAIN, _F_TERRAIN_INT = 10, 11

# PX4 parse_mavlink_mission_item: commands accepted with a global frame ...
_PX4_GLOBAL_COMMANDS = frozenset({
    16, 17, 19, 21, 22, 31,            # WAYPOINT, LOITER_UNLIM, LOITER_TIME, LAND, TAKEOFF, LOITER_TO_ALT
    80, 201, 195,                      # NAV_ROI, DO_SET_ROI, DO_SET_ROI_LOCATION
    84, 85, 4501,                      # VTOL_TAKEOFF, VTOL_LAND, CONDITION_GATE
    5000, 5001, 5002, 5003, 5004, 5100,  # fence return/vertices/circles, rally point
    400, 212,                          # ARM_DISARM, DO_AUTOTUNE_ENABLE
})
# ... and with MAV_FRAME_MISSION (2), the only frame PX4 takes for DO_* items.
_PX4_MISSION_FRAME_COMMANDS = frozenset({
    177, 80, 201, 42600, 211, 178, 179, 189, 2003, 203, 204, 205, 1000, 1001, 531, 2000, 2001,
    2500, 2501, 200, 206, 260, 214, 530, 534, 3000, 93, 20, 194, 197, 112, 114, 187, 212, 400,
})
# Fence and rally commands never belong in a plain mission (PX4 check_failed -> ERROR).
_FENCE_RALLY_COMMANDS = frozenset({5001, 5002, 5003, 5004, 5100})


@dataclass(frozen=True, kw_only=True)
class Personality:
    """One autopilot's behaviour on the wire. Times are wall-clock seconds (see protocol.py)."""

    name: str                          # "ardupilot" | "px4"
    autopilot: int                     # HEARTBEAT.autopilot
    modes: dict[str, int]              # mode name -> custom_mode
    home_slot: bool                    # seq 0 is home (ArduPilot)
    legacy_request: bool               # upload asks with MISSION_REQUEST instead of REQUEST_INT
    rerequest_s: float                 # re-send the outstanding request after this long
    transfer_timeout_s: float          # give up a stalled transfer after this long
    atomic_upload: bool                # new mission swapped in only on completion (PX4)
    nack_out_of_sequence: bool         # ACK INVALID_SEQUENCE (ArduPilot) or silently ignore (PX4)
    busy_result: int                   # MAV_MISSION_RESULT for a second transfer during one
    cancel_ack_on_timeout: bool        # ACK OPERATION_CANCELLED when giving up (ArduPilot)
    float_frames_on_download: bool     # frame 6 comes back as 3, 5 as 0 (ArduPilot)
    max_items_default: int             # capacity (ArduPilot: storage, PX4: dataman)
    main_loop_period_s: float = 0.0    # received messages are handled on this tick (0: at once)
    # wire-side parameters only; the flight model (aircraft.py) owns the flight parameters
    default_params: dict[str, float] = field(default_factory=dict)

    # -- modes -----------------------------------------------------------------------------
    def custom_mode(self, mode_name: str) -> int:
        return self.modes[mode_name]

    def mode_from_custom(self, custom_mode: int) -> str | None:
        """The mode name a GCS asks for with `custom_mode`, or None if this autopilot lacks it."""
        if self.name == "px4":
            main = (custom_mode >> 16) & 0xFF
            sub = (custom_mode >> 24) & 0xFF
            if main == PX4_MAIN_MANUAL:
                return "MANUAL"
            if main == PX4_MAIN_AUTO:
                return {PX4_SUB_AUTO_MISSION: "AUTO", PX4_SUB_AUTO_LOITER: "LOITER",
                        PX4_SUB_AUTO_RTL: "RTL"}.get(sub)
            return None
        for name, number in self.modes.items():
            if number == custom_mode and name in MODE_NAMES:
                return name
        return None

    def mode_from_command(self, param1: float, param2: float, param3: float) -> str | None:
        """MAV_CMD_DO_SET_MODE: p1 base mode, p2 custom (ArduPilot) or main mode (PX4), p3 sub mode."""
        if not int(param1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return None
        if self.name == "px4":
            return self.mode_from_custom(px4_custom_mode(int(param2), int(param3)))
        return self.mode_from_custom(int(param2))

    def base_mode(self, mode_name: str, armed: bool) -> int:
        flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if mode_name == "MANUAL":
            flags |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        else:
            flags |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
            if mode_name in ("AUTO", "RTL", "LOITER"):
                flags |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
        if armed:
            flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        return flags

    # -- mission items ---------------------------------------------------------------------
    def check_item(self, *, command: int, frame: int, mission_type: int) -> int:
        """MAV_MISSION_RESULT this autopilot gives an uploaded item (0 = accepted)."""
        if mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
            return mavlink.MAV_MISSION_ACCEPTED  # fence / rally: stored as given
        if self.name == "px4":
            if frame in (_F_GLOBAL, _F_REL, _F_GLOBAL_INT, _F_REL_INT):
                if command not in _PX4_GLOBAL_COMMANDS:
                    return mavlink.MAV_MISSION_UNSUPPORTED
                if command in _FENCE_RALLY_COMMANDS:
                    return mavlink.MAV_MISSION_ERROR
                return mavlink.MAV_MISSION_ACCEPTED
            if frame == _F_MISSION:
                if command not in _PX4_MISSION_FRAME_COMMANDS:
                    return mavlink.MAV_MISSION_UNSUPPORTED
                return mavlink.MAV_MISSION_ACCEPTED
            return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
        # ArduPilot (AP_Mission::mavlink_int_to_mission_cmd): unknown commands are stored and
        # skipped at run time; frames 0/2/3/5/6 plus terrain 10/11 (SITL is built with terrain).
        if frame not in (_F_GLOBAL, _F_MISSION, _F_REL, _F_GLOBAL_INT, _F_REL_INT,
                         _F_TERRAIN, _F_TERRAIN_INT):
            return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
        return mavlink.MAV_MISSION_ACCEPTED

    def stored_frame(self, frame: int) -> int:
        """The frame a download reports for an item uploaded in `frame`."""
        if self.float_frames_on_download:
            return {_F_REL_INT: _F_REL, _F_GLOBAL_INT: _F_GLOBAL, _F_TERRAIN_INT: _F_TERRAIN}.get(frame, frame)
        return frame


ARDUPILOT = Personality(
    name="ardupilot",
    autopilot=MAV_AUTOPILOT_ARDUPILOTMEGA,
    modes=dict(_ARDUPLANE_MODES),
    home_slot=True,
    legacy_request=True,
    rerequest_s=1.0,
    transfer_timeout_s=8.0,
    atomic_upload=False,
    nack_out_of_sequence=True,
    busy_result=mavlink.MAV_MISSION_DENIED,
    cancel_ack_on_timeout=True,
    float_frames_on_download=True,
    max_items_default=724,             # SITL: (storage - 4) / 15 bytes per command
    main_loop_period_s=0.02,           # 50 Hz: one tick per exchange, measured on SITL
    default_params={"MIS_TOTAL": 724.0},
)

PX4 = Personality(
    name="px4",
    autopilot=MAV_AUTOPILOT_PX4,
    modes=dict(_PX4_MODES),
    home_slot=False,
    legacy_request=False,
    rerequest_s=0.25,
    transfer_timeout_s=5.0,
    atomic_upload=True,
    nack_out_of_sequence=False,
    busy_result=mavlink.MAV_MISSION_ERROR,
    cancel_ack_on_timeout=False,
    float_frames_on_download=False,
    max_items_default=2000,            # dataman DM_KEY_WAYPOINTS_OFFBOARD_x capacity
    # the feasibility check's parameters (convoy_mav/sim/feasibility.py) at fixed-wing defaults:
    # ROMFS rc.fw_defaults sets MIS_TKO_LAND_REQ 2; FW_LND_ANG 5 deg (fw_mode_manager_params.c)
    default_params={"MIS_TKO_LAND_REQ": 2.0, "FW_LND_ANG": 5.0},
)

PERSONALITIES = {"ardupilot": ARDUPILOT, "px4": PX4}


def personality(name: str) -> Personality:
    from convoy_mav.errors import ConvoyMavError

    try:
        return PERSONALITIES[name]
    except KeyError:
        raise ConvoyMavError(f"autopilot: {name!r} is not a known personality; expected one of "
                             f"{', '.join(sorted(PERSONALITIES))}") from None
