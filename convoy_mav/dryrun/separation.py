"""Separation measured from telemetry: the closest approach between airborne aircraft, per phase.

The same rule as the plan's check (missions.separation): a pair is separated when it is at least
min_horizontal_m apart horizontally OR min_vertical_m vertically, and the closest approach is the
sample of least margin max(h / min_h, v / min_v). The figures come from what the ground station
received (formats.tlog Tracks): positions (GLOBAL_POSITION_INT: horizontal from lat/lon about the
convoy on the plan's earth, vertical from the altitude above sea level, so aircraft launched from
different ground compare right) resampled by linear interpolation onto one grid of plan time
(never across a telemetry gap longer than MAX_GAP_S: that stretch is not judged).

Time base. Each vehicle's samples are on its own clock since its T0 (the report's time base:
track time - tlog epoch - that vehicle's T0, as the coverage is measured); SITL instances sped up
do not keep one pace, so wall-clock times are never compared across vehicles.

Airborne: relative altitude above missions.separation.AIRBORNE_ALT_M, or, once it has been up,
still flying (groundspeed above FLYING_GROUNDSPEED_MPS: a landing's last metres). An aircraft
standing or rolling on the ground is not counted.

Phase of each sample: the mission item the vehicle reported as current (MISSION_CURRENT, which
the recorder keeps), its role in plan.json's timeline items mapped to a phase
(missions.separation.ROLE_PHASE; the circle is "join" until the aircraft's planned first entry,
"circle" after it); where no MISSION_CURRENT was heard yet, or the item has no role, the
timeline's time windows of the items on that aircraft's clock.

The launch area: when plan.json's crew launches everyone at T0 (`crew.interval_s` 0, or no
`crew`: a plan from before the crew), samples within the plan's `separation.not_judged_within_m`
of the launch point are not judged, as the plan states; with an interval every airborne sample is.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from convoy_mav.geo import earth_of, geodetic2enu
from convoy_mav.missions.separation import (
    AIRBORNE_ALT_M, GROUND, PHASES, ROLE_PHASE, SeparationCheck, closest_approaches)

FLYING_GROUNDSPEED_MPS = 8.0     # once airborne, an aircraft this fast near the ground still flies
GRID_STEP_S = 0.2                # telemetry arrives at 5 Hz per vehicle second
# Positions are not interpolated across a telemetry gap longer than this (seconds): on a 120 m
# circle at 23 m/s a 3 s chord lies 4 m inside the arc, an 8 s one (a link re-opened) 40 m.
MAX_GAP_S = 3.0


@dataclass(frozen=True)
class FlownTrack:
    """One aircraft's telemetry on its plan clock (seconds after its T0)."""

    name: str
    t_s: np.ndarray
    east_m: np.ndarray               # from the convoy centroid
    north_m: np.ndarray
    alt_amsl_m: np.ndarray
    relative_alt_m: np.ndarray
    groundspeed_mps: np.ndarray
    current_t_s: np.ndarray          # MISSION_CURRENT, same clock
    current_seq: np.ndarray


def flown_track(name: str, track, clock_offset_s: float, east_m: np.ndarray, north_m: np.ndarray) -> FlownTrack:
    """A formats.tlog Track on the plan clock: plan time = track time - clock_offset_s (the tlog
    epoch plus that vehicle's T0), east/north already computed about the convoy."""
    return FlownTrack(name=name, t_s=np.asarray(track.time_s, float) - clock_offset_s,
                      east_m=np.asarray(east_m, float), north_m=np.asarray(north_m, float),
                      alt_amsl_m=np.asarray(track.alt_amsl_m, float),
                      relative_alt_m=np.asarray(track.relative_alt_m, float),
                      groundspeed_mps=np.asarray(track.groundspeed_mps, float),
                      current_t_s=np.asarray(getattr(track, "current_time_s", np.empty(0)), float) - clock_offset_s,
                      current_seq=np.asarray(getattr(track, "current_seq", np.empty(0)), int))


def airborne(relative_alt_m: np.ndarray, groundspeed_mps: np.ndarray) -> np.ndarray:
    """Above AIRBORNE_ALT_M, or faster than FLYING_GROUNDSPEED_MPS after having been above it."""
    alt = np.asarray(relative_alt_m, float)
    up = alt > AIRBORNE_ALT_M
    been_up = np.maximum.accumulate(up) if up.size else up
    return up | (been_up & (np.asarray(groundspeed_mps, float) > FLYING_GROUNDSPEED_MPS))


# --- what plan.json says ----------------------------------------------------------------------

def rules(plan_doc: dict) -> tuple[float, float, float]:
    """(min_horizontal_m, min_vertical_m, not_judged_within_m) as the plan states them; a plan
    from before the 3-D check takes the scenario's values and the builder's launch area."""
    sep = plan_doc.get("separation") or {}
    sc_plan = (plan_doc.get("scenario") or {}).get("plan") or {}
    opts = (plan_doc.get("missions") or {}).get("options") or {}
    min_h = float(sep.get("min_horizontal_m") or opts.get("min_separation_m") or sc_plan.get("min_separation_m") or 50.0)
    min_v = sep.get("min_vertical_m")
    if min_v is None:
        min_v = sc_plan.get("min_vertical_separation_m", 30.0)
    crew = plan_doc.get("crew") or {}
    if float(crew.get("interval_s") or 0.0) > 0:
        return min_h, float(min_v), 0.0
    clear = sep.get("not_judged_within_m")
    if clear is None:
        clear = crew.get("launch_clear_m")
    if clear is None:
        clear = _launch_clear_m(plan_doc, opts, min_h)
    return min_h, float(min_v), float(clear)


def _launch_clear_m(plan_doc: dict, opts: dict, min_h: float) -> float:
    """The builder's launch area (build.launch_clear_m) from plan.json's options."""
    from dataclasses import fields

    from convoy_mav.missions import timeline as tl
    from convoy_mav.missions.build import launch_clear_m

    acs = plan_doc.get("aircraft") or []
    if len(acs) < 2:
        return 0.0
    given = {k: v for k, v in opts.items() if not isinstance(v, (dict, list))}
    o = SimpleNamespace(**{f.name: f.default for f in fields(tl.Options)} | given | {"min_separation_m": min_h})
    return float(launch_clear_m(SimpleNamespace(aircraft=[SimpleNamespace(radius_m=float(a["radius_m"]),
                                                                          autopilot=a.get("autopilot", "ardupilot"))
                                                          for a in acs]), o))


def _items(ac: dict) -> list[dict]:
    return sorted((ac.get("timeline") or {}).get("items") or [], key=lambda r: r["seq"])


def _first_entry_s(ac: dict, sched: dict) -> float | None:
    e = (ac.get("timeline") or {}).get("entry_times_s") or []
    return float(e[0]) if e else sched.get("first_entry_s")


def role_phases(items: list[dict]) -> dict[int, str]:
    """{seq: phase} of an aircraft's mission items (roles without a phase are left out). The
    line to the staging circle is "transit" after a departure waypoint, else the "climb"; a
    DO_CHANGE_SPEED takes the phase of the item before it."""
    roles = {int(r["seq"]): r["role"] for r in items}
    has_departure = "departure" in roles.values()
    out: dict[int, str] = {}
    for seq in sorted(roles):
        role = roles[seq]
        if role == "staging_arrive" and not has_departure:
            out[seq] = "climb"
        elif role in ROLE_PHASE:
            out[seq] = ROLE_PHASE[role]
        elif role == "speed" and seq - 1 in out:
            out[seq] = out[seq - 1]
        elif role == "speed":
            out[seq] = "takeoff"
    return out


def _after_circle(items: list[dict]) -> int | None:
    """The circle item's seq: any item after it is reached only by a landing."""
    return next((int(r["seq"]) for r in items if r.get("role") == "circle"), None)


def window_phases(items: list[dict], t_s: np.ndarray) -> np.ndarray:
    """The phase each time falls in by the timeline's item windows (GROUND before the first)."""
    t = np.asarray(t_s, float)
    out = np.full(t.shape, GROUND, dtype=object)
    ph = role_phases(items)
    for r in items:       # in seq order: a later item's window overwrites from its start on
        s = r.get("start_s")
        if s is None or int(r["seq"]) not in ph or (r.get("end_s") is not None and r["end_s"] <= s):
            continue
        out[t >= float(s)] = ph[int(r["seq"])]
    return out


def track_phases(ft: FlownTrack, items: list[dict], first_entry_s: float | None, t_s: np.ndarray) -> tuple[np.ndarray, str]:
    """(phase at each time, where it came from: "MISSION_CURRENT" or "timeline")."""
    t = np.asarray(t_s, float)
    out = window_phases(items, t)
    ph = role_phases(items)
    src = "timeline"
    if ft.current_seq.size:
        k = np.searchsorted(ft.current_t_s, t, side="right") - 1
        seq = np.where(k >= 0, ft.current_seq[np.clip(k, 0, None)], -1)
        circle = _after_circle(items)
        if circle is not None:      # the landing sequence after the unlimited loiter (DO_LAND_START ...)
            ph = ph | {s: "landing" for s in set(seq.tolist()) if s > circle and s not in ph}
        known = np.array([s in ph for s in seq.tolist()], bool)
        if known.any():
            src = "MISSION_CURRENT"
            out[known] = np.array([ph[s] for s in seq[known].tolist()], dtype=object)
    if first_entry_s is not None:
        out[(out == "circle") & (t <= first_entry_s)] = "join"
    return out, src


# --- the measurement --------------------------------------------------------------------------

def measure(plan_doc: dict, flown: dict[str, FlownTrack], *, step_s: float = GRID_STEP_S) -> tuple[SeparationCheck, dict]:
    """(the closest approaches flown, {name: phase source}) of the aircraft in `flown`."""
    min_h, min_v, clear = rules(plan_doc)
    names = [n for n in flown if flown[n].t_s.size >= 2]
    by_name = {a["name"]: a for a in plan_doc.get("aircraft", [])}
    sched = {s["name"]: s for s in plan_doc.get("schedule", [])}
    if not names:
        return closest_approaches(np.empty(0), [], np.zeros((0, 0, 3)), np.zeros((0, 0), bool),
                                  np.zeros((0, 0), object), min_horizontal_m=min_h, min_vertical_m=min_v,
                                  not_judged_within_m=clear), {}
    t0 = min(float(flown[n].t_s.min()) for n in names)
    t1 = max(float(flown[n].t_s.max()) for n in names)
    grid = np.arange(t0, t1 + 0.5 * step_s, step_s)
    pos = np.full((len(names), grid.size, 3), np.nan)
    air = np.zeros((len(names), grid.size), bool)
    phase = np.full((len(names), grid.size), GROUND, dtype=object)
    sources = {}
    lat0, lon0 = plan_doc["convoy_lat_deg"], plan_doc["convoy_lon_deg"]
    le, ln, _u = geodetic2enu(float(plan_doc["launch_lat_deg"]), float(plan_doc["launch_lon_deg"]), 0.0,
                              lat0, lon0, 0.0, earth=earth_of(plan_doc))
    launches = {r["name"]: r for r in (plan_doc.get("crew") or {}).get("launch") or []}
    judged = np.ones((len(names), grid.size), bool)
    for i, n in enumerate(names):
        ft = flown[n]
        order = np.argsort(ft.t_s, kind="stable")
        t = ft.t_s[order]
        inside = (grid >= t[0]) & (grid <= t[-1])
        # between two samples no further apart than MAX_GAP_S (or on one)
        nxt = np.clip(np.searchsorted(t, grid, side="left"), 0, t.size - 1)
        prv = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, t.size - 1)
        inside &= (t[nxt] - t[prv]) <= MAX_GAP_S
        for c, arr in enumerate((ft.east_m, ft.north_m, ft.alt_amsl_m)):
            pos[i, :, c] = np.where(inside, np.interp(grid, t, np.asarray(arr, float)[order]), np.nan)
        # airborne on the samples, then held to the grid from the sample at or before each time
        a = airborne(ft.relative_alt_m[order], ft.groundspeed_mps[order])
        k = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, None)
        air[i] = inside & a[k]
        ac = by_name.get(n, {})
        phase[i], sources[n] = track_phases(ft, _items(ac), _first_entry_s(ac, sched.get(n, {})), grid)
        if clear > 0:
            lr = launches.get(n)
            if lr is not None and lr.get("lat_deg") is not None:
                e0, n0, _u = geodetic2enu(float(lr["lat_deg"]), float(lr["lon_deg"]), 0.0, lat0, lon0, 0.0,
                                          earth=earth_of(plan_doc))
            else:
                e0, n0 = le, ln
            judged[i] = ~(np.hypot(pos[i, :, 0] - e0, pos[i, :, 1] - n0) <= clear)
    check = closest_approaches(grid, names, pos, air, phase, min_horizontal_m=min_h, min_vertical_m=min_v,
                               judged=judged if clear > 0 else None, not_judged_within_m=clear)
    return check, sources


def failures(check: SeparationCheck) -> list[str]:
    """One line per approach below the minimum (a pair whose two aircraft were in different
    phases is named once, with both)."""
    out, seen = [], set()
    for phase, a in check.conflicts:
        key = (a.pair, a.t_s)
        if key in seen:
            continue
        seen.add(key)
        out.append(f"separation: {a.describe()}, in the {phase} phase; below {check.min_horizontal_m:g} m "
                   f"horizontally" + (f" and {check.min_vertical_m:g} m vertically" if check.min_vertical_m > 0 else ""))
    return out


def from_tracks(plan_doc: dict, tracks: dict[str, tuple], enu_tracks: dict[str, tuple]) -> tuple[dict, list[str]]:
    """The dry run's separation: (report.json `separation`, failures). tracks {name: (formats.tlog
    Track, clock offset s: tlog epoch + that vehicle's T0)}; enu_tracks {name: (plan time, east,
    north)} as the coverage uses them."""
    flown = {n: flown_track(n, tr, off, enu_tracks[n][1], enu_tracks[n][2])
             for n, (tr, off) in tracks.items() if tr is not None and n in enu_tracks}
    check, sources = measure(plan_doc, flown)
    d = check.as_dict() | {"source": "telemetry", "phase_from": sources, "step_s": GRID_STEP_S}
    planned = (plan_doc.get("separation") or {}).get("by_phase") or {}
    d["planned_by_phase"] = {p: None if a is None else {"horizontal_m": a["horizontal_m"], "vertical_m": a["vertical_m"]}
                             for p, a in planned.items()}
    return d, failures(check)


def markdown_lines(rep: dict) -> list[str]:
    """report.md's section: the rule, then per phase the closest pair flown (and planned)."""
    s = rep.get("separation")
    if not s:
        return []
    planned = s.get("planned_by_phase") or {}
    lines = ["", "## Separation", "", f"- {s['rule']}"]
    c = s.get("closest")
    if c is None:
        lines.append("- no two aircraft were airborne together where judged")
        return lines
    lines.append(f"- closest: {c['pair'][0]} ({c['phases'][0]}) and {c['pair'][1]} ({c['phases'][1]}) at "
                 f"t = {c['t_s']} s, {c['horizontal_m']} m horizontally, {c['vertical_m']} m vertically: "
                 f"{'separated' if c['separated'] else 'BELOW THE MINIMUM'}")
    lines += ["", "| phase | closest pair | time s | their phases | horizontal m | vertical m | separated | planned h/v m |",
              "|---|---|---|---|---|---|---|---|"]
    for p in PHASES:
        if p not in s["by_phase"]:
            continue
        a, pl = s["by_phase"][p], planned.get(p)
        pl_txt = "-" if not pl else f"{pl['horizontal_m']}/{pl['vertical_m']}"
        if a is None:
            lines.append(f"| {p} | not judged | | | | | | {pl_txt} |")
            continue
        lines.append(f"| {p} | {a['pair'][0]}, {a['pair'][1]} | {a['t_s']} | {a['phases'][0]}, {a['phases'][1]} | "
                     f"{a['horizontal_m']} | {a['vertical_m']} | {'yes' if a['separated'] else 'NO'} | {pl_txt} |")
    return lines
