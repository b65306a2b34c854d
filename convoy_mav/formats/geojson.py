"""GeoJSON (RFC 7946) FeatureCollections of simple map features, written and read exactly.

Content is decided by the caller (convoy_mav.export builds the convoy disk, circles, entry points
and transit legs); this module only turns `Feature`s into text and back. Coordinates are
[longitude, latitude] in degrees (RFC 7946 order), written as JSON floats (exact round trip).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

from convoy_mav.errors import FormatError

KINDS = ("Point", "LineString", "Polygon")
__all__ = ["Feature", "dumps", "loads"]


@dataclass(frozen=True)
class Feature:
    """One map feature: kind, (lon_deg, lat_deg) vertices, JSON-ready properties.
    A Polygon's ring is closed (first vertex repeated last)."""

    kind: str
    coords: tuple[tuple[float, float], ...]
    properties: dict = field(default_factory=dict, compare=True, hash=False)


def _geometry(f: Feature) -> dict:
    if f.kind not in KINDS:
        raise FormatError(f"feature kind {f.kind!r}; expected one of {', '.join(KINDS)}")
    pts = [[float(lon), float(lat)] for lon, lat in f.coords]
    for lon, lat in pts:
        if not (math.isfinite(lon) and math.isfinite(lat) and -180 <= lon <= 180 and -90 <= lat <= 90):
            raise FormatError(f"feature {f.properties.get('name', f.kind)}: coordinate ({lon}, {lat}) "
                              "is not a finite lon/lat")
    if f.kind == "Point":
        if len(pts) != 1:
            raise FormatError(f"Point feature needs 1 coordinate, got {len(pts)}")
        return {"type": "Point", "coordinates": pts[0]}
    if f.kind == "LineString":
        if len(pts) < 2:
            raise FormatError("LineString feature needs at least 2 coordinates")
        return {"type": "LineString", "coordinates": pts}
    if len(pts) < 4 or pts[0] != pts[-1]:
        raise FormatError("Polygon feature needs a closed ring of at least 4 coordinates")
    return {"type": "Polygon", "coordinates": [pts]}


def dumps(features: list[Feature], *, name: str | None = None) -> str:
    doc = {"type": "FeatureCollection",
           "features": [{"type": "Feature", "properties": dict(f.properties), "geometry": _geometry(f)}
                        for f in features]}
    if name is not None:
        doc["name"] = name
    return json.dumps(doc, indent=2, allow_nan=False) + "\n"


def loads(text: str) -> list[Feature]:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(f"GeoJSON: not JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection":
        raise FormatError("GeoJSON: expected a FeatureCollection")
    out = []
    for k, ft in enumerate(doc.get("features", [])):
        g = (ft or {}).get("geometry") or {}
        kind = g.get("type")
        c = g.get("coordinates")
        if kind == "Point":
            pts = [c]
        elif kind == "LineString":
            pts = c
        elif kind == "Polygon":
            pts = c[0] if c else []
        else:
            raise FormatError(f"GeoJSON: features[{k}] geometry {kind!r}; expected one of {', '.join(KINDS)}")
        out.append(Feature(kind, tuple((float(p[0]), float(p[1])) for p in pts), dict(ft.get("properties") or {})))
    return out
