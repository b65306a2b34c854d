"""QGC WPL 110 text (the `.waypoints` files of Mission Planner and MAVProxy), read and written exactly.

A file holds exactly the item list that goes on the wire, one item per line: for ArduPilot that
list starts with the seq-0 home placeholder (Mission Planner's "home line"); for PX4 there is no
home slot and line 0 is the first real item. Lines are 12 TAB-separated fields
(`seq current frame command p1 p2 p3 p4 lat lon alt autocontinue`), as Mission Planner's
`savewaypoints` writes them: p1-p4 and lat/lon with 8 decimals, alt with 6.

Round trips are exact: `loads(dumps(items)) == items` (lat/lon are int 1e-7 degrees, which 8
decimals hold exactly; a float that 8 or 6 decimals cannot hold is written in full with repr), and
`dumps(loads(text)) == text` for any text `dumps` wrote. The reader is as lenient as pymavlink's
(any whitespace between fields, `#` comment lines and blank lines skipped, CRLF accepted) so files
written by other tools load too.
"""

from __future__ import annotations

import math

from convoy_mav.errors import FormatError
from convoy_mav.missions.items import MISSION_TYPE_MISSION, MissionItem, deg_to_e7

HEADER = "QGC WPL 110"
_NAV_WAYPOINT = 16

__all__ = ["HEADER", "dumps", "loads"]


def _fmt(value: float, decimals: int) -> str:
    """Mission Planner's fixed decimals, or repr when they would not give the value back."""
    value = float(value)
    if math.isnan(value):
        return "nan"
    text = f"{value:.{decimals}f}"
    if float(text) != value:
        text = repr(value)
    return text


def _fmt_e7(value_e7: int) -> str:
    """int degrees*1e7 -> degrees with 8 decimals, exact (no float rounding on the way)."""
    sign = "-" if value_e7 < 0 else ""
    whole, frac = divmod(abs(int(value_e7)), 10_000_000)
    return f"{sign}{whole}.{frac:07d}0"


def dumps(items: list[MissionItem]) -> str:
    """Mission items -> QGC WPL 110 text (header line, then one TAB-separated line per item)."""
    lines = [HEADER]
    for i, it in enumerate(items):
        if it.mission_type != MISSION_TYPE_MISSION:
            raise FormatError(f"item {i} (seq {it.seq}): mission_type {it.mission_type} cannot be "
                              f"written to a .waypoints mission file; expected {MISSION_TYPE_MISSION}")
        fields = [str(int(it.seq)), str(int(it.current)), str(int(it.frame)), str(int(it.command)),
                  _fmt(it.param1, 8), _fmt(it.param2, 8), _fmt(it.param3, 8), _fmt(it.param4, 8),
                  _fmt_e7(it.x), _fmt_e7(it.y), _fmt(it.z, 6), str(int(it.autocontinue))]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def _parse_e7(text: str, lineno: int, name: str) -> int:
    try:
        deg = float(text)
    except ValueError:
        raise FormatError(f"line {lineno}: {name} {text!r} is not a number; expected degrees") from None
    if not math.isfinite(deg):
        raise FormatError(f"line {lineno}: {name} {text!r} is not finite; expected degrees")
    return deg_to_e7(deg)


def loads(text: str) -> list[MissionItem]:
    """QGC WPL 110 text -> mission items, in file order, exactly as written."""
    if text.startswith("\ufeff"):
        text = text[1:]
    lines = text.splitlines()
    if not lines or lines[0].strip() != HEADER:
        first = lines[0].strip() if lines else ""
        raise FormatError(f"line 1: header {first[:40]!r}; expected {HEADER!r}")
    items: list[MissionItem] = []
    for lineno, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        f = line.split()
        if len(f) != 12:
            raise FormatError(f"line {lineno}: {len(f)} fields; expected 12 "
                              "(seq current frame command p1 p2 p3 p4 lat lon alt autocontinue)")
        try:
            seq, current, frame, command = (int(v) for v in f[0:4])
            autocontinue = int(f[11])
        except ValueError:
            raise FormatError(f"line {lineno}: seq/current/frame/command/autocontinue "
                              f"{f[0:4] + [f[11]]} must be integers") from None
        try:
            p1, p2, p3, p4, z = (float(v) for v in (*f[4:8], f[10]))
        except ValueError:
            raise FormatError(f"line {lineno}: params/alt {f[4:8] + [f[10]]} must be numbers") from None
        if command == 0 and seq == 0 and not items:
            command = _NAV_WAYPOINT   # Mission Planner's old home line, as pymavlink reads it
        items.append(MissionItem(seq=seq, current=current, frame=frame, command=command,
                                 param1=p1, param2=p2, param3=p3, param4=p4,
                                 x=_parse_e7(f[8], lineno, "latitude"),
                                 y=_parse_e7(f[9], lineno, "longitude"),
                                 z=z, autocontinue=autocontinue,
                                 mission_type=MISSION_TYPE_MISSION))
    return items
