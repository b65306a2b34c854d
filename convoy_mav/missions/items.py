"""The MAVLink-level mission item, independent of any transport or file format.

Fields mirror MISSION_ITEM_INT: x/y are latitude/longitude in degrees * 1e7 (int32) for global
frames (or local metres * 1e4 for local frames, which convoy-mav never writes), z is altitude in
metres in the item's frame. `seq` is the index on the wire (ArduPilot's seq 0 is its home slot).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

# MAV_FRAME values we use (common.xml)
FRAME_GLOBAL = 0                  # AMSL, float lat/lon (what Mission Planner's home line uses)
FRAME_MISSION = 2                 # no position: DO_* items (PX4 requires it for DO_*)
FRAME_GLOBAL_RELATIVE_ALT = 3     # relative to home, float lat/lon
FRAME_GLOBAL_INT = 5
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
FRAME_GLOBAL_TERRAIN_ALT_INT = 11

MISSION_TYPE_MISSION = 0


@dataclass(frozen=True, kw_only=True)
class MissionItem:
    """One mission item as MISSION_ITEM_INT carries it."""

    seq: int
    command: int
    frame: int = FRAME_GLOBAL_RELATIVE_ALT_INT
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0          # latitude, degrees * 1e7
    y: int = 0          # longitude, degrees * 1e7
    z: float = 0.0      # altitude, metres (frame decides the datum)
    mission_type: int = MISSION_TYPE_MISSION

    @property
    def lat_deg(self) -> float:
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        return self.y / 1e7

    @property
    def params(self) -> tuple[float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4)

    def with_seq(self, seq: int) -> "MissionItem":
        return replace(self, seq=seq)

    def same_as(self, other: "MissionItem", *, param_tol: float = 1e-3, z_tol_m: float = 0.01,
                xy_tol: int = 1) -> bool:
        """Equal as an autopilot stores it: frames 3<->6 and 0<->5 are the same datum (ArduPilot
        returns float frames), params compared within tolerance, NaN equal to NaN."""
        def norm_frame(f: int) -> int:
            return {FRAME_GLOBAL_RELATIVE_ALT: FRAME_GLOBAL_RELATIVE_ALT_INT,
                    FRAME_GLOBAL: FRAME_GLOBAL_INT}.get(f, f)

        def close(a: float, b: float, tol: float) -> bool:
            if math.isnan(a) or math.isnan(b):
                return math.isnan(a) and math.isnan(b)
            return abs(a - b) <= tol

        return (self.seq == other.seq and self.command == other.command
                and norm_frame(self.frame) == norm_frame(other.frame)
                and self.mission_type == other.mission_type
                and all(close(a, b, param_tol) for a, b in zip(self.params, other.params))
                and abs(self.x - other.x) <= xy_tol and abs(self.y - other.y) <= xy_tol
                and close(self.z, other.z, z_tol_m))


def deg_to_e7(deg: float) -> int:
    """Degrees -> int32 degrees * 1e7, rounded (not truncated: truncation biases by up to 1.1 cm)."""
    return int(round(deg * 1e7))
