"""`convoy-mav plan SCENARIO --out DIR`: a plan and its missions written as the files people load.

`write_plan_dir(plan, out_dir)` writes, per aircraft, `<name>.plan` (QGroundControl) and
`<name>.waypoints` (QGC WPL 110: Mission Planner, MAVProxy, the uploader), plus `plan.json`,
`plan.geojson`, `plan.kml` and `plan.png`. The directory is built aside and swapped in
(`fileio.atomic_replace_dir`): a failed run leaves an existing DIR exactly as it was.
`read_plan_dir(dir)` reads plan.json and every aircraft's `.waypoints` back for the uploader.
"""

from __future__ import annotations

import io
import json
import dataclasses
import math
from pathlib import Path

from convoy_mav.errors import FormatError
from convoy_mav.fileio import atomic_replace_dir, atomic_write_bytes, atomic_write_text
from convoy_mav.formats import geojson, kml, qgc_plan, waypoints
from convoy_mav.formats.geojson import Feature
from convoy_mav.formats.plan_dir import read_plan_dir  # noqa: F401  (the reader beside the writer)
from convoy_mav.geo import earth_of, enu2geodetic
from convoy_mav.missions.build import Fleet, build_missions, schedule
from convoy_mav.missions.items import MissionItem

__all__ = ["write_plan_dir", "read_plan_dir", "plan_document", "map_features", "render_png"]


def _ll(plan, e_m: float, n_m: float) -> tuple[float, float]:
    lat, lon, _ = enu2geodetic(e_m, n_m, 0.0, plan.convoy_lat_deg, plan.convoy_lon_deg, plan.convoy_alt_amsl_m,
                               earth=earth_of(plan))
    return lat, lon


def _ring(plan, ce: float, cn: float, radius_m: float, n: int = 72) -> tuple[tuple[float, float], ...]:
    pts = []
    for k in range(n + 1):
        a = 2 * math.pi * (k % n) / n
        lat, lon = _ll(plan, ce + radius_m * math.cos(a), cn + radius_m * math.sin(a))
        pts.append((lon, lat))
    return tuple(pts)


def _jsonable(v):
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if hasattr(v, "item") and callable(v.item):      # numpy scalars
        return _jsonable(v.item())
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return {f.name: _jsonable(getattr(v, f.name)) for f in dataclasses.fields(v)}
    return v


def _item_times(ap, f, where: dict) -> list[dict]:
    """When each item is the current one (seconds after T0; end None = for ever)."""
    t_to = f.t_takeoff_done_s
    rows = []
    t_l = f.t_launch_s
    spans = {"home": (None, None), "takeoff": (t_l, t_to),
             "speed": (t_l, t_l) if ap.autopilot == "ardupilot" else (t_to, t_to),
             "departure": (t_to, f.t_departure_s),
             "staging_arrive": (f.t_departure_s if f.departure is not None else t_to, f.t_arrive_s),
             "staging": (f.t_arrive_s, f.t_exit_s),
             "join": (f.t_exit_s, f.t_join_s), "circle": (f.t_join_s, None),
             # PX4's landing sequence after the unlimited loiter: never current
             "land_approach": (None, None), "land": (None, None)}
    for key, seq in sorted(where.items(), key=lambda kv: kv[1]):
        s, e = spans[key]
        rows.append({"seq": seq, "role": key, "start_s": None if s is None else round(s, 3),
                     "end_s": None if e is None else round(e, 3)})
    return rows


# How far a vehicle may stand from its planned launch point, and face off the runway heading,
# before upload and start refuse it: a take-off 25 m further along the runway is about 1 s
# earlier at 22 m/s (a 2 % cell's handoff slack is 0.15-0.26 s, the default's 2.7 s), and
# ArduPlane climbs out on the heading it faces (NAV_TAKEOFF's position is ignored).
LAUNCH_POSITION_TOLERANCE_M = 25.0
LAUNCH_HEADING_TOLERANCE_DEG = 10.0


def crew_brief(plan, fleet: Fleet) -> dict:
    """What the launch crew must do for the plan to hold (plan.json `crew`): where each aircraft
    stands, the one heading all face, the order and the cadence; and the tolerances within which
    upload and start accept a vehicle."""
    from convoy_mav.missions.build import launch_interval_s

    heading = fleet.flights[0].takeoff_heading_deg if fleet.flights else 0.0
    order = sorted(zip(plan.aircraft, fleet.flights), key=lambda af: af[1].t_launch_s)
    return {
        "heading_deg": round(float(heading), 2),
        "heading_from": getattr(plan, "launch_heading_from", "launch.heading_deg"),
        "interval_s": launch_interval_s(plan),
        "order": [ap.name for ap, _f in order],
        "launch": [{"name": ap.name, "sysid": ap.sysid, "launch_s": round(f.t_launch_s, 3),
                    "lat_deg": plan.launch_lat_deg, "lon_deg": plan.launch_lon_deg,
                    "alt_amsl_m": plan.launch_alt_amsl_m} for ap, f in order],
        "position_tolerance_m": LAUNCH_POSITION_TOLERANCE_M,
        "heading_tolerance_deg": LAUNCH_HEADING_TOLERANCE_DEG,
    }


def crew_lines(crew: dict) -> list[str]:
    """The crew's brief in words (printed by `plan --out` and the dry run)."""
    first = crew["launch"][0] if crew.get("launch") else None
    where = (f"from {first['lat_deg']:.7f}, {first['lon_deg']:.7f} ({first['alt_amsl_m']:.0f} m AMSL)"
             if first else "")
    head = f"on heading {crew['heading_deg']:.0f} deg ({crew['heading_from']})"
    order = ", ".join(crew["order"])
    if crew["interval_s"] > 0 and len(crew["order"]) > 1:
        last = crew["launch"][-1]
        when = (f"one every {crew['interval_s']:g} s in the order {order} "
                f"({last['name']} at +{last['launch_s']:.0f} s)")
    elif len(crew["order"]) > 1:
        when = f"all at T0 ({order}): a lab start; a crew launches one at a time ([launch] interval_s)"
    else:
        when = f"{order} at T0"
    return [f"crew       launch {where} {head}, {when}",
            f"           each within {crew['position_tolerance_m']:g} m of its launch point and "
            f"{crew['heading_tolerance_deg']:g} deg of the heading (upload and start refuse it otherwise)"]


def plan_document(plan, fleet: Fleet, missions: dict[str, list[MissionItem]], seqs: dict[str, dict],
                  timing: str, files: dict[str, dict], relief=None) -> dict:
    """plan.json: plan.to_dict() plus each aircraft's files, timeline, staging, and the schedule."""
    doc = plan.to_dict()
    sched = schedule(fleet, seqs)
    sep = fleet.separation
    doc["missions"] = {
        "timing": timing,
        "t0": "common mission start (form a) / reference of the release schedule (form b)",
        "t_join_s": round(fleet.t_join_s, 3), "t_entry_s": round(fleet.t_entry_s, 3),
        "entry_spacing_s": round(fleet.lap_s / max(1, len(plan.aircraft)), 3),
        "lap_s": round(fleet.lap_s, 4),          # as flown: true airspeed, ArduPlane's wider loiter
        "plan_lap_s": plan.lap_s,
        "eas2tas": round(fleet.options.eas2tas, 5),
        "entry_error_s": round(fleet.entry_error_s, 3),
        "entry_error_for": {"speed_frac": fleet.entry_error_speed_frac, "radius_m": fleet.entry_error_radius_m},
        "warnings": list(fleet.warnings),
        "options": {k: _jsonable(getattr(fleet.options, k)) for k in fleet.options.__dataclass_fields__},
    }
    doc["predicted_min_separation"] = None if sep is None else {
        "min_m": round(sep.min_m, 2), "pair": list(sep.pair), "t_s": round(sep.t_s, 1),
        "horizontal_m": round(sep.horizontal_m, 2), "vertical_m": round(sep.vertical_m, 2)}
    # every pair in 3-D through every phase (missions.separation); the key above is the builder's
    # older check (same altitude rule, before the circles), kept for its readers
    from convoy_mav.missions.separation import plan_separation
    doc["separation"] = plan_separation(plan, fleet).as_dict()
    doc["schedule"] = sched
    doc["crew"] = crew_brief(plan, fleet)
    if relief is not None:               # a watch longer than a battery: who relieves whom
        from convoy_mav.missions.relief_brief import relief_doc
        doc["relief"] = relief_doc(relief, [ap.name for ap in plan.aircraft])
    for ac, ap, f in zip(doc["aircraft"], plan.aircraft, fleet.flights):
        sc_lat, sc_lon = _ll(plan, *f.staging_center)
        sk_lat, sk_lon = _ll(plan, *f.staging_command_center)
        ck_lat, ck_lon = _ll(plan, *f.circle_command_center)
        ac["sysid"] = ap.sysid
        ac["autopilot"] = ap.autopilot
        ac["files"] = files[ap.name]
        ac["items"] = len(missions[ap.name])
        ac["takeoff_heading_deg"] = round(f.takeoff_heading_deg, 2)
        ac["launch_s"] = round(f.t_launch_s, 3)
        ac["transit_alt_m"] = f.transit_alt_m
        ac["transit_layer"] = fleet.transit_layers[ap.index] if ap.index < len(fleet.transit_layers) else 0
        ac["commanded_radius_m"] = f.circle_cmd_radius_m
        ac["flown_radius_m"] = round(f.circle_radius_m, 2)
        # the loiter item's centre: the planned one moved back by the autopilot's offset in wind
        ac["commanded_center_lat_deg"], ac["commanded_center_lon_deg"] = ck_lat, ck_lon
        ac["commanded_center_offset_m"] = round(math.dist(f.circle_command_center, f.circle_center), 2)
        ac["true_airspeed_mps"] = round(f.airspeed_mps, 3)
        ac["staging"] = {"center_lat_deg": sc_lat, "center_lon_deg": sc_lon, "radius_m": f.staging_cmd_radius_m,
                         "commanded_center_lat_deg": sk_lat, "commanded_center_lon_deg": sk_lon,
                         "flown_radius_m": round(f.staging_radius_m, 2),
                         "turns": f.hold_turns, "loiter_time_s": f.hold_time_s, "lap_s": round(f.staging_lap_s, 3),
                         "leg_m": round(f.leg_m, 2), "exit_error_bound_s": round(f.exit_error_bound_s, 3)}
        ac["timeline"] = {
            "events": [{"name": e.name, "t_s": round(e.t_s, 3), "e_m": round(e.e_m, 2), "n_m": round(e.n_m, 2),
                        "alt_m": round(e.alt_m, 2)} for e in f.events],
            "items": _item_times(ap, f, seqs[ap.name]),
            "entry_times_s": [round(t, 3) for t in f.entry_times_s],
        }
    return _jsonable(doc)


def map_features(plan, fleet: Fleet) -> list[Feature]:
    """Convoy disk, protection and staging circles, entry points, transit legs, launch."""
    feats = [Feature("Polygon", _ring(plan, 0.0, 0.0, plan.sensor_radius_m),
                     {"name": "convoy disk", "role": "convoy", "radius_m": round(plan.sensor_radius_m, 2)})]
    lat, lon = plan.convoy_lat_deg, plan.convoy_lon_deg
    feats.append(Feature("Point", ((lon, lat),), {"name": "convoy", "role": "convoy_center"}))
    feats.append(Feature("Point", ((plan.launch_lon_deg, plan.launch_lat_deg),), {"name": "launch", "role": "launch"}))
    seen = set()
    for ap, f in zip(plan.aircraft, fleet.flights):
        key = (round(ap.center_e_m, 1), round(ap.center_n_m, 1), round(f.circle_radius_m, 1))
        if key not in seen:
            seen.add(key)
            feats.append(Feature("Polygon", _ring(plan, ap.center_e_m, ap.center_n_m, f.circle_radius_m),
                                 {"name": f"circle {ap.name}" if plan.layout != "shared" else "protection circle",
                                  "role": "circle", "radius_m": f.circle_cmd_radius_m,
                                  "flown_radius_m": round(f.circle_radius_m, 2), "direction": ap.direction,
                                  "altitude_m": ap.altitude_m}))
        feats.append(Feature("Polygon", _ring(plan, *f.staging_center, f.staging_radius_m, 48),
                             {"name": f"{ap.name} staging", "role": "staging", "aircraft": ap.name,
                              "radius_m": f.staging_cmd_radius_m, "flown_radius_m": round(f.staging_radius_m, 2),
                              "altitude_m": f.transit_alt_m}))
        feats.append(Feature("Point", ((ap.entry_lon_deg, ap.entry_lat_deg),),
                             {"name": f"{ap.name} entry", "role": "entry", "aircraft": ap.name,
                              "first_entry_s": round(f.entry_times_s[0], 2) if f.entry_times_s else None}))
        jlat, jlon = _ll(plan, *f.join)
        feats.append(Feature("Point", ((jlon, jlat),), {"name": f"{ap.name} join", "role": "join",
                                                        "aircraft": ap.name, "t_s": round(f.t_join_s, 2)}))
        legs = f.transit_points
        feats.append(Feature("LineString", tuple((lo, la) for la, lo in (_ll(plan, *p) for p in legs)),
                             {"name": f"{ap.name} transit", "role": "transit", "aircraft": ap.name}))
        feats.append(Feature("LineString", tuple((lo, la) for la, lo in (_ll(plan, *p) for p in (f.exit, f.join))),
                             {"name": f"{ap.name} join leg", "role": "join_leg", "aircraft": ap.name,
                              "leg_m": round(f.leg_m, 1)}))
    return feats


def render_png(plan, fleet: Fleet) -> bytes:
    """A picture of the geometry in local ENU metres (matplotlib, Agg canvas; no global state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    fig = Figure(figsize=(8, 8), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.add_patch(Circle((0, 0), plan.sensor_radius_m, color="tab:red", alpha=0.3, label="convoy disk (r)"))
    ax.plot([0], [0], "r+", ms=10)
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"]
    for ap, f in zip(plan.aircraft, fleet.flights):
        c = colors[ap.index % len(colors)]
        ax.add_patch(Circle((ap.center_e_m, ap.center_n_m), f.circle_radius_m, fill=False, color=c, lw=1.5))
        ax.add_patch(Circle(f.staging_center, f.staging_radius_m, fill=False, color=c, lw=0.8, ls="--"))
        path = f.transit_points
        ax.plot([p[0] for p in path], [p[1] for p in path], color=c, lw=0.6, alpha=0.7)
        ax.plot([f.exit[0], f.join[0]], [f.exit[1], f.join[1]], color=c, lw=0.9)
        ax.plot([ap.entry_e_m], [ap.entry_n_m], "o", color=c, ms=5)
        ax.plot([f.join[0]], [f.join[1]], "s", color=c, ms=4)
        ax.annotate(ap.name, f.join, textcoords="offset points", xytext=(4, 4), fontsize=8, color=c)
        ax.annotate(f"{ap.name} staging", f.staging_center, fontsize=7, color=c, ha="center")
    ax.plot([fleet.flights[0].launch[0]], [fleet.flights[0].launch[1]], "k^", ms=8, label="launch")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(f"{plan.scenario.name}: N={plan.n_aircraft}, R={plan.turn_radius_m:.0f} m, "
                 f"r={plan.sensor_radius_m:.0f} m, lap {plan.lap_s:.1f} s")
    ax.grid(True, lw=0.3)
    ax.legend(loc="upper left", fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def write_plan_dir(plan, out_dir: Path, *, timing: str | None = None, opts=None,
                   fleet: Fleet | None = None) -> list[Path]:
    """Build every aircraft's mission and write the plan directory atomically; returns the paths.
    timing: "mission" (form a, staging holds end by themselves) or "release" (form b, staging
    loiters wait for the ground; plan.json's schedule says when to release each aircraft); None:
    missions.build.default_timing (release when the crew launches one at a time)."""
    from convoy_mav.missions.build import default_timing

    timing = timing or default_timing(plan)
    fleet, missions, seqs = build_missions(plan, timing=timing, opts=opts, fleet=fleet)   # refusals raise here
    out_dir = Path(out_dir)
    files = {ap.name: {"waypoints": f"{ap.name}.waypoints", "qgc_plan": f"{ap.name}.plan"} for ap in plan.aircraft}
    texts: dict[str, str] = {}
    for ap in plan.aircraft:
        items = missions[ap.name]
        texts[files[ap.name]["waypoints"]] = waypoints.dumps(items)
        texts[files[ap.name]["qgc_plan"]] = qgc_plan.dumps(
            items, autopilot=ap.autopilot, home=(plan.launch_lat_deg, plan.launch_lon_deg, plan.launch_alt_amsl_m),
            cruise_speed_mps=ap.airspeed_mps)
    from convoy_mav.missions.relief_brief import relief_for
    rp = relief_for(plan, fleet)         # once: plan.json `relief` and relief.png
    doc = plan_document(plan, fleet, missions, seqs, timing, files, relief=rp)
    if rp is not None and timing == "release":
        # each relief an aircraft of the plan, flying its slot's flight laps later (missions.relief_sorties)
        from convoy_mav.missions.build import launch_interval_s
        from convoy_mav.missions.landing import vertical_step_m
        from convoy_mav.missions.relief_sorties import add_relief_sorties, relief_separation
        extra = add_relief_sorties(doc, missions, rp, [ap.name for ap in plan.aircraft], vertical_step_m(plan),
                                   0.5 * launch_interval_s(plan))
        rsep = relief_separation(plan, fleet, rp)
        if rsep is not None:
            # every pair through the reliefs: climb-out, hold, leg and join among the aircraft on station
            doc["relief"]["separation"] = _jsonable(rsep.as_dict())
            doc["relief"]["separation_lines"] = rsep.summary_lines()
            if not rsep.separated:
                doc["missions"]["warnings"].append(
                    f"reliefs: closest {rsep.closest.describe()}: below the minimum separation; not safe to fly")
        home = (plan.launch_lat_deg, plan.launch_lon_deg, plan.launch_alt_amsl_m)
        for ac in doc["aircraft"][len(plan.aircraft):]:
            items = extra[ac["name"]]
            texts[ac["files"]["waypoints"]] = waypoints.dumps(items)
            texts[ac["files"]["qgc_plan"]] = qgc_plan.dumps(items, autopilot=ac["autopilot"], home=home,
                                                            cruise_speed_mps=float(ac["airspeed_mps"]))
    texts["plan.json"] = json.dumps(doc, indent=2, allow_nan=False) + "\n"
    feats = map_features(plan, fleet)
    texts["plan.geojson"] = geojson.dumps(feats, name=plan.scenario.name)
    texts["plan.kml"] = kml.dumps(feats, name=f"convoy-mav {plan.scenario.name}")
    pngs = {"plan.png": render_png(plan, fleet)}
    if rp is not None:
        from convoy_mav.missions.relief_brief import relief_png
        pngs["relief.png"] = relief_png(rp, [ap.name for ap in plan.aircraft],
                                        f"{plan.scenario.name}: relief schedule, {rp.airframes} airframes")

    def build(tmp: Path) -> None:
        for name, text in texts.items():
            atomic_write_text(tmp / name, text)
        for name, png in pngs.items():
            atomic_write_bytes(tmp / name, png)

    atomic_replace_dir(out_dir, build)
    return [out_dir / n for n in [*texts, *pngs]]



