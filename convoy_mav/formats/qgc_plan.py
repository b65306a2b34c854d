"""QGroundControl `.plan` JSON, written the way QGroundControl writes it, read back exactly.

Layout (QGC plan file format and its loaders, see mavlink-facts.md section 4b): top level
`fileType: "Plan"`, `version: 1`, `groundStation`, and all of `mission`, `geoFence` and
`rallyPoints` (QGC's PlanMasterController refuses a file without any of them, even empty).
`mission` has `version: 2`, `firmwareType` (MAV_AUTOPILOT: 3 ArduPilot, 12 PX4), `vehicleType`
(MAV_TYPE 1 fixed wing), `cruiseSpeed`, `hoverSpeed`, `globalPlanAltitudeMode`,
`plannedHomePosition` [lat, lon, AMSL] and `items`: SimpleItem objects with `command`, `frame`,
`autoContinue` (bool), `doJumpId`, `params` (exactly 7: p1-p4, lat, lon, alt; NaN as null), and
for items with a position `Altitude`, `AltitudeMode` (1 relative, 2 absolute, 4 terrain frame)
and `AMSLAltAboveTerrain` together.

Home: QGC keeps home out of `items`. For ArduPilot the model's seq-0 home placeholder becomes
`plannedHomePosition` and is rebuilt from it on reading; for PX4 (no home slot) the home is the
launch position given to `dumps`. Frames are written as the model has them (convoy-mav uses 6,
GLOBAL_RELATIVE_ALT_INT, and 2 for DO items; QGC and MAVSDK read any MAV_FRAME).

`loads(dumps(items, ...)).items == items` exactly: lat/lon are written as the float nearest to
x/1e7, which reads back to the same integer; params are JSON floats (repr, exact).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from convoy_mav.errors import FormatError
from convoy_mav.missions.items import (FRAME_GLOBAL, FRAME_MISSION, MISSION_TYPE_MISSION, MissionItem,
                                       deg_to_e7)

FIRMWARE_TYPE = {"ardupilot": 3, "px4": 12}       # MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_PX4
AUTOPILOT_OF = {v: k for k, v in FIRMWARE_TYPE.items()}
VEHICLE_TYPE_FIXED_WING = 1
_NAV_WAYPOINT = 16
_ALT_MODE = {3: 1, 6: 1, 0: 2, 5: 2, 10: 4, 11: 4}  # frame -> QGC AltitudeMode
_POSITIONAL = {16, 17, 18, 19, 21, 22, 31}

__all__ = ["QgcPlan", "dumps", "loads", "FIRMWARE_TYPE"]


@dataclass(frozen=True)
class QgcPlan:
    """What a .plan file holds, at MAVLink level (items as the autopilot will get them)."""

    items: list[MissionItem]
    autopilot: str                       # "ardupilot" | "px4"
    home_lat_deg: float
    home_lon_deg: float
    home_alt_amsl_m: float
    vehicle_type: int = VEHICLE_TYPE_FIXED_WING
    cruise_speed_mps: float | None = None
    ground_station: str = "convoy-mav"


def _num(v: float):
    v = float(v)
    return None if math.isnan(v) else v


def _item_json(it: MissionItem, jump_id: int) -> dict:
    positional = it.command in _POSITIONAL and it.frame != FRAME_MISSION
    lat = it.x / 1e7 if it.frame != FRAME_MISSION else 0.0
    lon = it.y / 1e7 if it.frame != FRAME_MISSION else 0.0
    d = {}
    if positional:
        d["AMSLAltAboveTerrain"] = None
        d["Altitude"] = _num(it.z)
        d["AltitudeMode"] = _ALT_MODE.get(it.frame, 1)
    d.update({"autoContinue": bool(it.autocontinue), "command": int(it.command), "doJumpId": jump_id,
              "frame": int(it.frame),
              "params": [_num(it.param1), _num(it.param2), _num(it.param3), _num(it.param4),
                         lat, lon, _num(it.z)],
              "type": "SimpleItem"})
    return d


def dumps(items: list[MissionItem], *, autopilot: str, home: tuple[float, float, float] | None = None,
          cruise_speed_mps: float | None = None, vehicle_type: int = VEHICLE_TYPE_FIXED_WING,
          ground_station: str = "convoy-mav") -> str:
    """Mission items -> .plan JSON text. ArduPilot: items[0] is the home placeholder and gives
    plannedHomePosition (`home` ignored). PX4: `home` (lat, lon, AMSL) is required."""
    if autopilot not in FIRMWARE_TYPE:
        raise FormatError(f"autopilot {autopilot!r}; expected one of {', '.join(FIRMWARE_TYPE)}")
    body = list(items)
    if autopilot == "ardupilot":
        if not body or body[0].seq != 0:
            raise FormatError("ArduPilot mission: item 0 (home placeholder) missing")
        h = body.pop(0)
        home_list = [h.x / 1e7, h.y / 1e7, float(h.z)]
    else:
        if home is None:
            raise FormatError("PX4 mission: plannedHomePosition needs home=(lat, lon, AMSL)")
        home_list = [float(home[0]), float(home[1]), float(home[2])]
    for it in body:
        if it.mission_type != MISSION_TYPE_MISSION:
            raise FormatError(f"item seq {it.seq}: mission_type {it.mission_type}; a .plan mission "
                              f"holds only mission items ({MISSION_TYPE_MISSION})")
    doc = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": ground_station,
        "mission": {
            "cruiseSpeed": cruise_speed_mps if cruise_speed_mps is not None else 15,
            "firmwareType": FIRMWARE_TYPE[autopilot],
            "globalPlanAltitudeMode": 1,
            "hoverSpeed": 5,
            "items": [_item_json(it, k + 1) for k, it in enumerate(body)],
            "plannedHomePosition": home_list,
            "vehicleType": vehicle_type,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    return json.dumps(doc, indent=4, sort_keys=False, allow_nan=False) + "\n"


def _f(v, where: str) -> float:
    if v is None:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise FormatError(f"{where}: {v!r} is not a number")
    return float(v)


def loads(text: str) -> QgcPlan:
    """.plan JSON text -> QgcPlan (items numbered as the autopilot takes them: ArduPilot from the
    rebuilt home at 0, PX4 from 0; the first item is marked current, as MAVSDK's import does)."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(f".plan: not JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise FormatError(".plan: fileType must be 'Plan'")
    for key in ("version", "groundStation", "mission", "geoFence", "rallyPoints"):
        if key not in doc:
            raise FormatError(f".plan: key {key!r} missing; QGroundControl requires it")
    m = doc["mission"]
    for key in ("version", "firmwareType", "plannedHomePosition", "items"):
        if key not in m:
            raise FormatError(f".plan: mission.{key} missing")
    if m["version"] != 2:
        raise FormatError(f".plan: mission.version {m['version']!r}; expected 2")
    autopilot = AUTOPILOT_OF.get(m["firmwareType"])
    if autopilot is None:
        raise FormatError(f".plan: mission.firmwareType {m['firmwareType']!r}; expected 3 (ArduPilot) or 12 (PX4)")
    home = m["plannedHomePosition"]
    if not (isinstance(home, list) and len(home) == 3):
        raise FormatError(".plan: mission.plannedHomePosition must be [lat, lon, AMSL alt]")
    hlat, hlon, halt = (_f(v, "mission.plannedHomePosition") for v in home)
    items: list[MissionItem] = []
    if autopilot == "ardupilot":
        items.append(MissionItem(seq=0, command=_NAV_WAYPOINT, frame=FRAME_GLOBAL, current=1,
                                 x=deg_to_e7(hlat), y=deg_to_e7(hlon), z=halt))
    for k, d in enumerate(m["items"]):
        where = f".plan: mission.items[{k}]"
        if not isinstance(d, dict) or d.get("type") != "SimpleItem":
            raise FormatError(f"{where}: type {d.get('type') if isinstance(d, dict) else d!r}; "
                              "only SimpleItem is supported")
        for key in ("command", "frame", "autoContinue", "params"):
            if key not in d:
                raise FormatError(f"{where}.{key} missing")
        p = d["params"]
        if not isinstance(p, list) or len(p) != 7:
            raise FormatError(f"{where}.params: expected a list of 7 numbers")
        vals = [_f(v, f"{where}.params") for v in p]
        frame = int(d["frame"])
        x = deg_to_e7(vals[4]) if frame != FRAME_MISSION and math.isfinite(vals[4]) else 0
        y = deg_to_e7(vals[5]) if frame != FRAME_MISSION and math.isfinite(vals[5]) else 0
        items.append(MissionItem(seq=len(items), command=int(d["command"]), frame=frame,
                                 current=1 if not items else 0, autocontinue=int(bool(d["autoContinue"])),
                                 param1=vals[0], param2=vals[1], param3=vals[2], param4=vals[3],
                                 x=x, y=y, z=0.0 if math.isnan(vals[6]) else vals[6]))
    return QgcPlan(items=items, autopilot=autopilot, home_lat_deg=hlat, home_lon_deg=hlon,
                   home_alt_amsl_m=halt, vehicle_type=int(m.get("vehicleType", VEHICLE_TYPE_FIXED_WING)),
                   cruise_speed_mps=m.get("cruiseSpeed"), ground_station=str(doc["groundStation"]))
