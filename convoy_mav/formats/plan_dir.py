"""A plan directory read back: plan.json and each aircraft's `.waypoints` (what
convoy_mav.export.write_plan_dir writes). Light on purpose: `upload` reads plans without
importing the exporter's planner, KML and geodesy."""

from __future__ import annotations

import json
from pathlib import Path

from convoy_mav.errors import FormatError
from convoy_mav.formats import waypoints
from convoy_mav.missions.items import MissionItem


def read_plan_dir(plan_dir: Path) -> tuple[dict, dict[str, list[MissionItem]]]:
    """(plan.json as a dict, {aircraft name: items from its .waypoints}) of a written plan dir."""
    plan_dir = Path(plan_dir)
    pj = plan_dir / "plan.json"
    if not pj.is_file():
        raise FormatError(f"{pj}: missing; expected a directory written by `convoy-mav plan --out`")
    try:
        doc = json.loads(pj.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise FormatError(f"{pj}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    missions: dict[str, list[MissionItem]] = {}
    for i, ac in enumerate(doc.get("aircraft", [])):
        try:
            name, fn = ac["name"], ac["files"]["waypoints"]
        except (KeyError, TypeError):
            raise FormatError(f"{pj}: aircraft[{i}] lacks name or files.waypoints") from None
        path = plan_dir / fn
        if not path.is_file():
            raise FormatError(f"{path}: missing (named in plan.json aircraft[{i}].files.waypoints)")
        try:
            missions[name] = waypoints.loads(path.read_text(encoding="utf-8"))
        except FormatError as exc:
            raise FormatError(f"{path}: {exc}") from None
    return doc, missions
