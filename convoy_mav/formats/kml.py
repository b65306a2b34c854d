"""KML (Google Earth) of the same map features as geojson.py, written with simplekml.

`dumps(features)` builds the document with simplekml (points as placemarks, lines as
LineStrings, polygons as outlined, half-transparent Polygons, each named from its `name`
property, the other properties as ExtendedData). `loads(text)` reads back kind, coordinates,
name and extended data with the standard library's XML parser, so a written file can be
checked; KML stores coordinates as decimal text (simplekml writes them with repr precision).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import simplekml

from convoy_mav.errors import FormatError
from convoy_mav.formats.geojson import Feature

_NS = {"k": "http://www.opengis.net/kml/2.2"}
__all__ = ["dumps", "loads"]


def dumps(features: list[Feature], *, name: str = "convoy-mav plan") -> str:
    doc = simplekml.Kml(name=name)
    for f in features:
        props = dict(f.properties)
        label = str(props.get("name", f.kind))
        coords = [(float(lon), float(lat)) for lon, lat in f.coords]
        if f.kind == "Point":
            obj = doc.newpoint(name=label, coords=coords)
        elif f.kind == "LineString":
            obj = doc.newlinestring(name=label, coords=coords)
            obj.style.linestyle.width = 2
        elif f.kind == "Polygon":
            obj = doc.newpolygon(name=label, outerboundaryis=coords)
            obj.style.polystyle.color = simplekml.Color.changealphaint(60, simplekml.Color.red
                                                                      if props.get("role") == "convoy"
                                                                      else simplekml.Color.blue)
        else:
            raise FormatError(f"feature kind {f.kind!r}; expected Point, LineString or Polygon")
        for key, value in props.items():
            if key != "name":
                obj.extendeddata.newdata(name=str(key), value=str(value))
    return _renumber_ids(doc.kml())


def _renumber_ids(text: str) -> str:
    """simplekml numbers objects from a process-wide counter; renumber them 1.. in document
    order (ids and their #references) so the same features always give the same text."""
    mapping: dict[str, str] = {}
    for old in re.findall(r' id="(\d+)"', text):
        mapping.setdefault(old, str(len(mapping) + 1))
    text = re.sub(r' id="(\d+)"', lambda m: f' id="{mapping[m.group(1)]}"', text)
    return re.sub(r">#(\d+)<", lambda m: f">#{mapping.get(m.group(1), m.group(1))}<", text)


def loads(text: str) -> list[Feature]:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise FormatError(f"KML: not XML ({exc})") from None
    out = []
    for pm in root.iter(f"{{{_NS['k']}}}Placemark"):
        name_el = pm.find("k:name", _NS)
        props = {"name": name_el.text if name_el is not None else ""}
        for d in pm.findall("k:ExtendedData/k:Data", _NS):
            v = d.find("k:value", _NS)
            props[d.get("name")] = v.text if v is not None else ""
        for kind, path in (("Point", "k:Point/k:coordinates"), ("LineString", "k:LineString/k:coordinates"),
                           ("Polygon", "k:Polygon/k:outerBoundaryIs/k:LinearRing/k:coordinates")):
            el = pm.find(path, _NS)
            if el is not None:
                pts = []
                for tok in (el.text or "").split():
                    parts = tok.split(",")
                    pts.append((float(parts[0]), float(parts[1])))
                out.append(Feature(kind, tuple(pts), props))
                break
    return out
