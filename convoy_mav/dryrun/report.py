"""Dry-run analysis and reports: what was planned against what the telemetry shows.

`analyse` is pure (numbers in, dict out); `write_report` writes report.json, report.md and
coverage.png through convoy_mav.fileio.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np

from convoy_mav.dryrun.coverage import measure_coverage
from convoy_mav.dryrun.track import circle_stats, roll_start_s
from convoy_mav.fileio import atomic_write_bytes, atomic_write_text
from convoy_mav.geo import earth_of
from convoy_mav.scenario import GROUND_GIVEN, ground_note

# A plan that claims continuous coverage passes when the measured window is at least this
# covered: one telemetry sample period of rounding at the edges of a pass, nothing more.
CONTINUOUS_MIN_FRACTION = 0.995
# A plan with too few aircraft passes when coverage is within this of what it promised.
PARTIAL_TOLERANCE = 0.03
LOSS_TOLERANCE = 0.02        # an aircraft lost, k < N left: coverage within 2 points of the paper's bound
# A common offset of every aircraft's first entry (all early or all late together) does not
# open a gap; what does is one aircraft's error relative to the others, which the handoff
# slack must absorb. The common offset is reported, and fails only past this, seconds.
COMMON_OFFSET_TOLERANCE_S = 10.0


def flown_lap_s(plan_doc: dict) -> float:
    """The lap the aircraft really fly (true airspeed, autopilot's loiter radius), as the missions
    time their slots; the plan's nominal lap when plan.json has no mission timeline."""
    return float((plan_doc.get("missions") or {}).get("lap_s") or plan_doc["lap_s"])


def _plan_time(track, epoch_s: float, t0_vehicle_s: float) -> np.ndarray:
    return track.time_s - epoch_s - t0_vehicle_s


def common_start_skew(start, tracks: dict, epoch_s: float) -> dict[str, tuple[float, float]]:
    """{name: (start skew, the part of it taken out), vehicle seconds} of a common start.

    All aircraft are switched to AUTO at one instant of the ground's clock, but each vehicle
    acts on it a few milliseconds apart, and T0 on its clock is an estimate; on vehicles sped
    up X times (SITL at 10x) those milliseconds are X times as many vehicle seconds, so a lab
    run would judge the missions by a start skew ten times a real one. Each vehicle's real
    start is where its take-off roll begins (the same fixed delay after AUTO on every one of
    them: 0.02 s apart on SITL when the commands happened to land together). Of its skew from
    the fleet's median, (1 - 1/X) is taken out: what is left is the skew a start at 1x would
    have had. Aircraft with no roll in the record (started airborne) are left as they are."""
    if getattr(start, "start_mode", "") != "common":
        return {}
    rolls, scale = {}, {}
    for s in start.statuses:
        tr = tracks.get(s.sysid)
        if tr is None or s.t0_vehicle_s is None or len(tr) < 3:
            continue
        t = _plan_time(tr, epoch_s, s.t0_vehicle_s)
        roll = roll_start_s(t, tr.groundspeed_mps, after_s=-0.5)
        if roll is not None:
            rolls[s.name] = roll
            scale[s.name] = max(1.0, float(s.time_scale or 1.0))
    if len(rolls) < 2:
        return {}
    mid = float(np.median(list(rolls.values())))
    return {n: (r - mid, (r - mid) * (1.0 - 1.0 / scale[n])) for n, r in rolls.items()}


def _after_loss_lines(al: dict | None) -> list[str]:
    if not al:
        return []
    lost = al.get("found_lost") or {}
    found = "; ".join(f"{n} found lost at +{lost[n][0]:.0f} s ({lost[n][1]})" for n in al["taken_out"] if n in lost)
    return [f"- taken out: {', '.join(al['taken_out'])}" + (f"; {found}" if found else "")
            + f"; {al['flying']} left, " + ("re-spaced evenly" if al["respaced"] else "not re-spaced")
            + f"; the paper's bound for {al['flying']}: {100 * al['paper_bound']:.1f} %", ""]


def analyse(plan_doc: dict, *, upload, start, tracks: dict, window: tuple[float, float],
            options, epoch_s: float) -> tuple[dict, dict[str, tuple]]:
    """(report as a JSON-ready dict, {name: (plan time s, east m, north m)} from the convoy).

    `tracks` are formats.tlog Tracks keyed by sysid, stamped epoch_s + vehicle time."""
    t_from, t_to = window
    r = float(plan_doc["sensor_radius_m"])
    lap = float(plan_doc["lap_s"])
    flown_lap = flown_lap_s(plan_doc)
    continuous = bool(plan_doc.get("continuous", plan_doc["covered_fraction"] >= 1.0))
    rep: dict = {
        "scenario": plan_doc.get("scenario_source"),
        "options": {k: getattr(options, k) for k in ("speedup", "laps", "settle_laps", "loss", "duplicate",
                                                     "reorder", "backend", "timing", "seed", "start")
                    if hasattr(options, k)}
                   | {"keep_phase": getattr(options, "keep_phase_effective", options.keep_phase)}
                   | ({"speedup": None} if getattr(options, "connect", ()) else {}),   # theirs, measured
        "planned": {
            "n_required": plan_doc["n_required"], "n_aircraft": plan_doc["n_aircraft"],
            "turn_radius_m": plan_doc["turn_radius_m"], "sensor_radius_m": r, "lap_s": lap,
            "flown_lap_s": flown_lap, "dwell_s": plan_doc["dwell_s"], "covered_fraction": plan_doc["covered_fraction"],
            "handoff_slack_s": plan_doc["handoff_slack_s"],
            "radius_error_m": [plan_doc.get("radius_error_min_m"), plan_doc.get("radius_error_max_m")],
            "convoy_ground_alt_amsl_m": plan_doc.get("convoy_alt_amsl_m"),
            "convoy_ground_from": plan_doc.get("convoy_ground_from", GROUND_GIVEN),
            "launch_alt_amsl_m": plan_doc.get("launch_alt_amsl_m"),
        },
        "window_s": [t_from, t_to],
        "upload": [{"aircraft": o.name, "sysid": o.sysid, "status": o.status, "reason": o.reason,
                    "holds": o.holds, "attempts": o.attempts, "elapsed_s": round(o.elapsed_s, 3)}
                   for o in upload.outcomes],
        "failures": [],
    }
    fails = rep["failures"]
    for o in upload.outcomes:
        if o.status != "verified":
            fails.append(f"{o.name}: upload {o.status}: {o.reason}")
    if start is None:
        rep["passed"] = False
        return rep, {}
    by_name = {a["name"]: a for a in plan_doc["aircraft"]}
    sched = {s["name"]: s for s in plan_doc.get("schedule", [])}
    conv_lat, conv_lon = plan_doc["convoy_lat_deg"], plan_doc["convoy_lon_deg"]
    enu_tracks: dict[str, tuple] = {}
    aircraft = []
    skew = common_start_skew(start, tracks, epoch_s)
    t0_of = {s.name: (None if s.t0_vehicle_s is None else s.t0_vehicle_s + skew.get(s.name, (0.0, 0.0))[1])
             for s in start.statuses}
    # aircraft the rehearsal took out of the sky (--lose): start must find each lost; the window
    # is the others', re-spaced without them (issue 18)
    taken = set(getattr(options, "lose_s", None) or {})
    found_lost = {n for _t, n, _why in getattr(start, "lost", [])}
    respaced = getattr(start, "respaced", None) or []
    shifts = respaced[-1][2] if respaced else {}
    # reliefs in flight (control.relief): each aircraft of a slot's chain of sorties is judged on
    # its slot only while it held it -- a relief once measured on it, a relieved one until it left
    swaps = [w.to_json() for w in getattr(start, "swaps", None) or []]
    span: dict[str, list[float]] = {}
    for w in swaps:
        span.setdefault(w["relief"], [-math.inf, math.inf])[0] = \
            w["on_slot_s"] if w["on_slot_s"] is not None else math.inf
        span.setdefault(w["relieved"], [-math.inf, math.inf])[1] = \
            w["leave_s"] if w["leave_s"] is not None else math.inf
    for s in start.statuses:
        a = by_name[s.name]
        row = {"aircraft": s.name, "sysid": s.sysid, "started": s.started, "error": s.error}
        aircraft.append(row)
        if s.name in taken:
            row["taken_out"] = True
            if s.name not in found_lost:
                fails.append(f"{s.name}: taken out (--lose) but start never found it lost")
        elif s.error:
            fails.append(f"{s.name}: start: {s.error}")
        if hasattr(start, "in_flight"):
            row["in_flight"] = start.in_flight(s.name)      # circle measured in flight, corrections
        tr = tracks.get(s.sysid)
        if tr is None or len(tr) < 3 or s.t0_vehicle_s is None:
            fails.append(f"{s.name}: no position telemetry received")
            continue
        t = _plan_time(tr, epoch_s, t0_of[s.name])
        if s.name in skew:
            row["start_skew_s"], row["start_skew_removed_s"] = (round(v, 3) for v in skew[s.name])
        e, n = tr.enu_m(conv_lat, conv_lon, earth=earth_of(plan_doc))
        enu_tracks[s.name] = (t, e, n)
        k = (t >= t_from) & (t <= t_to)
        if s.name in span:
            lo, hi = span[s.name]
            k &= (t >= lo) & (t <= hi)
            row["held_slot_s"] = [None if not math.isfinite(v) else round(v, 1) for v in (lo, hi)]
        row["samples_in_window"] = int(k.sum())
        if s.name in taken:
            continue                   # silent since it was taken out: nothing to judge in the window
        if s.name in span and k.sum() < 3:
            continue                   # a relief or relieved one that did not hold its slot in the window
        if k.sum() >= 3:
            ce, cn = a["center_e_m"], a["center_n_m"]
            st = circle_stats(e[k] - ce, n[k] - cn)
            err = st.mean_radius_m - a["radius_m"]
            lo, hi = rep["planned"]["radius_error_m"]
            row["flown"] = {"mean_radius_m": round(st.mean_radius_m, 2), "min_radius_m": round(st.min_radius_m, 2),
                            "max_radius_m": round(st.max_radius_m, 2), "commanded_radius_m": a.get("commanded_radius_m"),
                            "planned_radius_m": round(a["radius_m"], 2), "radius_error_m": round(err, 2),
                            "direction": st.direction, "center_offset_m": round(st.center_offset_m, 2)}
            if st.direction != a["direction"]:
                fails.append(f"{s.name}: flew {st.direction}, planned {a['direction']}")
            if lo is not None and hi is not None and not (lo <= err <= hi):
                fails.append(f"{s.name}: flown radius {st.mean_radius_m:.1f} m is {err:+.1f} m from the planned "
                             f"{a['radius_m']:.1f} m, outside the plan's margin {lo:+.1f}..{hi:+.1f} m")
        else:
            fails.append(f"{s.name}: only {int(k.sum())} position samples in the coverage window")
    cov = measure_coverage(enu_tracks, sensor_radius_m=r, t_from_s=t_from, t_to_s=t_to)
    # when continuous coverage really began: the end of the last gap between the first planned
    # entry and the end of the window (the transient before the steady window is reported here)
    firsts = [s_["first_entry_s"] for s_ in sched.values() if s_.get("first_entry_s") is not None]
    established = None
    if enu_tracks and firsts:
        early = measure_coverage(enu_tracks, sensor_radius_m=r, t_from_s=min(firsts), t_to_s=t_to)
        established = early.gaps[-1].end_s if early.gaps else min(firsts)
    # Slot error of every pass in the window: its entry time against the nearest planned entry
    # (first planned entry + k flown laps). Coverage depends on phase modulo a lap only, so a
    # whole-lap difference is no error.
    errors = {}
    # the spacing re-timed in flight for the lap actually flown (control.fleet): entries are
    # judged against that timeline, not the one planned for the lap the plan expected
    retimed = getattr(start, "retimed_entries", None) or {}
    for row in aircraft:
        name = row["aircraft"]
        if name in taken:
            continue
        planned = sched.get(name, {}).get("first_entry_s")
        row["planned_first_entry_s"] = planned
        if name in retimed:
            planned, row["retimed_lap_s"] = retimed[name][0], round(retimed[name][1], 2)
        shift = (getattr(start, "slot_shift_s", None) or {}).get(name)
        if shift:
            # re-spaced without the lost: the slot it keeps that much later (control.phase.respace;
            # already in its re-timed entry)
            row["respaced_shift_s"] = round(shift, 2)
        inside = [p for p in cov.passes if p.aircraft == name]
        if name in span:
            inside = [p for p in inside if span[name][0] <= p.enter_s <= span[name][1]]
            if not inside:
                continue
        mine = [p for p in inside if not p.clipped]       # whole passes: entry and exit seen
        if len(respaced) > 1 or (respaced and swaps):
            # slots moved again in the window (re-spaced for a loss, then whole again once a spare
            # flew in): each is judged on the slots it keeps at the end, once phase keeping had two
            # laps to get there
            mine = [p for p in mine if p.enter_s >= respaced[-1][0] + 2 * flown_lap]
        row["passes_in_window"] = len(inside)
        row["mean_dwell_s"] = round(float(np.mean([p.dwell_s for p in mine])), 2) if mine else None
        if not inside:
            fails.append(f"{name}: never inside the convoy disk in the window")
            continue
        if planned is None or not mine:
            continue        # e.g. r >= R: one aircraft inside all the time has no slot to miss
        lap_i = retimed[name][1] if name in retimed else flown_lap
        errs = [((p.enter_s - planned + lap_i / 2) % lap_i) - lap_i / 2 for p in mine]
        errors[name] = float(np.median(errs))
        row["slot_error_s"] = round(errors[name], 2)
    common = float(np.median(list(errors.values()))) if errors else 0.0
    slack = plan_doc.get("handoff_slack_s")
    rep["timing"] = {"common_slot_offset_s": round(common, 2),
                     "handoff_slack_s": None if slack is None else round(float(slack), 2)}
    slack = float(slack) if slack is not None else math.inf
    if abs(common) > COMMON_OFFSET_TOLERANCE_S:
        fails.append(f"entries are {common:+.1f} s off the timeline in common "
                     f"(tolerance {COMMON_OFFSET_TOLERANCE_S} s): the timeline does not model the flight")
    for row in aircraft:
        name = row["aircraft"]
        if name in errors:
            rel = errors[name] - common
            row["relative_slot_error_s"] = round(rel, 2)
            if continuous and abs(rel) > slack:
                fails.append(f"{name}: enters {rel:+.1f} s off its slot relative to the fleet; "
                             f"the handoff slack is {slack:.2f} s")
    spacing = cov.entry_spacing_s()
    rep["aircraft"] = aircraft
    rep["coverage"] = {
        "covered_fraction": round(cov.covered_fraction, 4),
        "planned_continuous_from_s": round(min(firsts), 2) if firsts else None,
        "continuous_from_s": None if established is None else round(established, 2),
        "gaps": [[round(g.start_s, 2), round(g.duration_s, 2)] for g in cov.gaps],
        "longest_gap_s": round(cov.longest_gap_s, 2),
        "min_handoff_overlap_s": None if cov.min_overlap_s is None else round(cov.min_overlap_s, 2),
        "entry_spacing_s": {"planned": round((getattr(start, "retimed_lap_s", None) or flown_lap)
                                             / (plan_doc["n_aircraft"] - len(taken) or 1), 2),
                            "min": round(min(spacing), 2) if spacing else None,
                            "max": round(max(spacing), 2) if spacing else None},
    }
    if taken:
        # k left, spaced evenly: the paper's best for k (continuous when the dwells still fill the lap)
        from convoy_mav.planner.fleet import coverage as paper_coverage

        k = plan_doc["n_aircraft"] - len(taken)
        bound = paper_coverage(k, float(plan_doc.get("lap_s") or flown_lap), float(plan_doc["dwell_s"])).covered_fraction \
            if k > 0 else 0.0
        rep["coverage"]["after_loss"] = {
            "taken_out": sorted(taken), "flying": k, "paper_bound": round(bound, 4), "respaced": bool(shifts),
            "found_lost": {n: [round(t, 1), why] for t, n, why in getattr(start, "lost", [])},
            "respaced_at_s": round(respaced[-1][0], 1) if respaced else None}
        continuous = continuous and bound >= 1.0
        if not continuous and cov.covered_fraction < bound - LOSS_TOLERANCE:
            fails.append(f"coverage {cov.covered_fraction:.1%} with {k} left; the paper's bound for {k} is "
                         f"{bound:.1%} (tolerance {100 * LOSS_TOLERANCE:.0f} points)")
    if continuous and cov.covered_fraction < CONTINUOUS_MIN_FRACTION:
        fails.append(f"coverage {cov.covered_fraction:.1%} over the window; the plan promised continuous "
                     f"(longest gap {cov.longest_gap_s:.1f} s)")
    if not continuous and not taken and cov.covered_fraction < plan_doc["covered_fraction"] - PARTIAL_TOLERANCE:
        fails.append(f"coverage {cov.covered_fraction:.1%}; the plan promised {plan_doc['covered_fraction']:.1%}")
    # the closest approach between airborne aircraft, per phase, each on its own clock (dryrun.separation)
    from convoy_mav.dryrun.separation import from_tracks as separation_from_tracks
    rep["separation"], sep_fails = separation_from_tracks(
        plan_doc, {s.name: (tracks.get(s.sysid), epoch_s + t0_of[s.name]) for s in start.statuses
                   if t0_of.get(s.name) is not None}, enu_tracks)
    fails.extend(sep_fails)
    if swaps:
        rep["relief"] = _swaps(plan_doc, swaps, cov, tracks, epoch_s, t0_of, enu_tracks, start, fails,
                               landed_required=bool(getattr(options, "land", True)))
    rep["time_base"] = {"tlog_epoch_s": epoch_s, "t0_vehicle_s": t0_of,
                        "t0_ground_estimate_s": {s.name: s.t0_vehicle_s for s in start.statuses}}
    if skew:
        spread = max(v[0] for v in skew.values()) - min(v[0] for v in skew.values())
        left = max(v[0] - v[1] for v in skew.values()) - min(v[0] - v[1] for v in skew.values())
        rep["start_skew"] = {"spread_s": round(spread, 3), "spread_left_s": round(left, 3),
                             "time_scale": round(max(s.time_scale or 1.0 for s in start.statuses), 2)}
    rep["passed"] = not fails
    return rep, enu_tracks


def _swaps(plan_doc: dict, swaps: list[dict], cov, tracks: dict, epoch_s: float, t0_of: dict,
           enu_tracks: dict, start, fails: list[str], landed_required: bool = True) -> dict:
    """report.json `relief`: each swap with the coverage gap round it (from a lap before the relief
    was measured on the slot to a lap after the relieved one left), the closest approach between
    the two, and whether the relieved one came down (its last telemetry on the ground, stopped)."""
    from convoy_mav.dryrun.separation import flown_track, measure

    lap = flown_lap_s(plan_doc)
    sysid = {st.name: st.sysid for st in start.statuses}
    lost = {n for _t, n, _why in getattr(start, "lost", [])}
    out = []
    for w in swaps:
        row = dict(w)
        lo = (w["on_slot_s"] if w["on_slot_s"] is not None else w["planned_on_slot_s"] or 0.0) - lap
        hi = (w["leave_s"] if w["leave_s"] is not None else lo + 2 * lap) + lap
        near = [g for g in cov.gaps if g.end_s > lo and g.start_s < hi]
        row["gap_s"] = round(max((min(g.end_s, hi) - max(g.start_s, lo) for g in near), default=0.0), 2)
        flown = {n: flown_track(n, tracks[sysid[n]], epoch_s + t0_of[n], enu_tracks[n][1], enu_tracks[n][2])
                 for n in (w["relieved"], w["relief"])
                 if tracks.get(sysid.get(n)) is not None and t0_of.get(n) is not None and n in enu_tracks}
        if len(flown) == 2:
            c = measure(plan_doc, flown)[0].as_dict().get("closest")
            row["closest"] = c
        ft = flown.get(w["relieved"])
        if w["leave_s"] is not None and ft is not None and ft.t_s.size:
            down = bool(ft.relative_alt_m[-1] < 3.0 and ft.groundspeed_mps[-1] < 1.0)
            row["relieved_landed"] = down or w["landed_s"] is not None
        if w["relieved"] in lost:
            # its relief flew as its spare: nothing to send home; judged by the coverage
            row["relieved_lost"] = True
            if w["on_slot_s"] is None:
                fails.append(f"relief: {w['relief']}, {w['relieved']}'s spare, never flew its slot")
        elif w["leave_s"] is None:
            fails.append(f"relief: {w['relief']} was never measured on {w['slot']}'s slot; {w['relieved']} "
                         f"stayed on it")
        elif landed_required and not row.get("relieved_landed"):
            fails.append(f"relief: {w['relieved']} was sent home at +{w['leave_s']:.0f} s but not seen landed")
        if row["gap_s"] > 0 and not row.get("relieved_lost"):
            fails.append(f"relief: coverage broke for {row['gap_s']:.1f} s while {w['relief']} took "
                         f"{w['slot']}'s slot from {w['relieved']}")
        out.append(row)
    return {"swaps": out, "done": sum(1 for w in out if w["leave_s"] is not None or w.get("relieved_lost"))}


def _swap_lines(rel: dict | None) -> list[str]:
    if not rel:
        return []
    rows = []
    for w in rel["swaps"]:
        c = w.get("closest") or {}
        rows.append([w["slot"], w["relieved"] + (" (lost)" if w.get("relieved_lost") else ""), w["relief"],
                     _fig(w["planned_on_slot_s"], 0), _fig(w["on_slot_s"], 0), _fig(w["leave_s"], 0),
                     "lost" if w.get("relieved_lost") else "yes" if w.get("relieved_landed") else "no", _fig(w["gap_s"], 1),
                     "-" if not c else f"{c.get('horizontal_m', 0):.0f} / {c.get('vertical_m', 0):.0f}"])
    return ["", "## Reliefs in flight", "",
            f"{rel['done']} of {len(rel['swaps'])} swaps done: each relieved aircraft left only once its relief "
            f"was measured on the slot for a lap (times s after T0; closest approach between the two, "
            f"horizontal / vertical m)", "",
            *_table(["slot", "relieved", "relief", "planned on slot", "on slot", "left", "landed", "gap s",
                     "closest h / v m"], rows)]


def _num(v, fmt: str = ".2f", none: str = "unbounded") -> str:
    """A figure for the report; None is how plan.json writes an unbounded one (r >= R)."""
    return none if v is None else format(v, fmt)


def _fig(v, decimals: int = 2, unit: str = "", *, none: str = "-", signed: bool = False) -> str:
    """A figure as report.md shows it: rounded to `decimals`, with its unit, never -0.00; None
    (not measured, or unbounded as plan.json writes it) is `none`; infinity is "unbounded"."""
    if v is None:
        return none
    if isinstance(v, bool):
        return "yes" if v else "no"
    x = float(v)
    if math.isinf(x):
        return "unbounded"
    x = round(x, decimals) + 0.0          # + 0.0: -0.0 becomes 0.0
    text = f"{x:+.{decimals}f}" if signed else f"{x:.{decimals}f}"
    return f"{text} {unit}" if unit else text


def _pct(p) -> str:
    return "-" if p is None else f"{100 * float(p):g} %"


def _option_rows(opts: dict) -> list[tuple[str, str]]:
    """The dry run's options as (option, value with unit) rows: no Python reprs."""
    o = dict(opts)
    rows = []
    if "speedup" in o:
        v = o.pop("speedup")
        rows.append(("speed-up", "the vehicles' own clock (measured)" if v is None
                     else f"{float(v):g}x (vehicle seconds per wall second)"))
    if "laps" in o:
        laps = float(o.pop("laps"))
        settle = o.pop("settle_laps", None)
        rows.append(("coverage window", f"{laps:g} lap{'' if laps == 1 else 's'}"
                     + (f", after {float(settle):g} settle lap{'' if settle == 1 else 's'}" if settle is not None
                        else "")))
    faults = [(k, o.pop(k)) for k in ("loss", "duplicate", "reorder") if k in o]
    if faults:
        rows.append(("link faults", ", ".join(f"{k} {_pct(v)}" for k, v in faults)))
    names = {"backend": "upload backend", "timing": "timing", "start": "start", "keep_phase": "phase keeping",
             "seed": "random seed"}
    words = {"timing": {"mission": "mission (offsets held in the missions)",
                        "release": "release (staging loiters released from the ground)"},
             "keep_phase": {True: "on (airspeed)", False: "off"}}
    for k, v in sorted(o.items(), key=lambda kv: kv[0] == "seed"):     # the seed last
        shown = words.get(k, {}).get(v) if isinstance(v, (str, bool)) else None
        if shown is None:
            shown = ("yes" if v else "no") if isinstance(v, bool) else ("-" if v is None else
                                                                           f"{v:g}" if isinstance(v, float) else str(v))
        rows.append((names.get(k, k.replace("_", " ")), shown))
    return rows


def _flown_lines(flown: dict | None) -> list[str]:
    """Which vehicles flew and how they were started."""
    if not flown:
        return []
    how = ("all armed, then switched to their missions at one instant; no correction in flight"
           if flown["start"] == "common" else
           "each started at its scheduled offset by `convoy-mav start`" +
           (", phase kept by airspeed" if flown.get("keep_phase") else ", no phase keeping"))
    lines = ["", "## Vehicles", "",
             f"- {'fake vehicles started by the dry run' if flown['vehicles'] == 'fake' else 'vehicles run by the user'}"
             f" on {', '.join(flown['connections'])}", f"- start: {flown['start']} ({how})"]
    for name, v in (flown.get("ready") or {}).items():
        lines.append(f"- {name}: sysid {v['sysid']}, {v['autopilot']} (MAV_TYPE {v['mav_type']}) on {v['link']}, "
                     f"ready to arm, armed normally")
    differ = flown.get("plan_vs_vehicles") or []
    if differ:
        lines.append("- planned again with what the vehicles say:" if flown.get("replanned", True) else
                     "- flown as it is; the vehicles differ from the plan directory's assumptions:")
        lines += [f"  - {d}" for d in differ]
    return lines


def _in_flight_lines(rep: dict) -> list[str]:
    """The circle each aircraft was measured flying in flight, and the corrections made."""
    lines = []
    for a in rep.get("aircraft", []):
        f = a.get("in_flight") or {}
        m = f.get("measured")
        if not m and not f.get("corrections"):
            continue
        txt = (f"- {a['aircraft']}: measured in flight R {m['radius_m']:.1f} m, centre {m['center_offset_m']:.1f} m "
               f"off, rms {m['rms_residual_m']:.1f} m, lap {m['lap_s']:.1f} s" if m else f"- {a['aircraft']}: not measured")
        for c in f.get("corrections") or []:
            txt += (f"; t = {c['t_s']:.0f} s loiter {c['old_radius_m']:g} -> {c['new_radius_m']:g} m"
                    + (f", centre moved {c['center_shift_m']:.1f} m" if c["center_shift_m"] else "")
                    + ("" if c["ok"] else f" FAILED ({c['error']})"))
        lines.append(txt)
    return ["", "### Flown circle, corrected in flight", "", *lines] if lines else []


def _skew_lines(rep: dict) -> list[str]:
    k = rep.get("start_skew")
    if not k:
        return []
    x = k["time_scale"]
    return [f"- common start: the take-off rolls began {k['spread_s']:.2f} s apart (vehicle time"
            + (f", {1000 * k['spread_s'] / x:.0f} ms of ground time at {x:g}x); measured as a start at 1x "
               f"would have flown, {k['spread_left_s']:.3f} s apart" if x > 1.0 else ")")]


def _plan_lines(p: dict) -> list[str]:
    lo, hi = (p.get("radius_error_m") or [None, None])[:2]
    margin = (f"R {_fig(lo, 1, signed=True)} to {_fig(hi, 1, 'm', signed=True)}" if lo is not None and hi is not None
              else "none (not continuous even at the commanded radius)")
    flown_lap = p.get("flown_lap_s")
    lap = _fig(p["lap_s"], 2, "s") + (f" (flown {_fig(flown_lap, 2, 's')})"
                                      if flown_lap is not None and abs(flown_lap - p["lap_s"]) >= 0.005 else "")
    lines = [f"- {p['n_aircraft']} aircraft ({p['n_required']} required), R {_fig(p['turn_radius_m'], 1, 'm')}, "
             f"r {_fig(p['sensor_radius_m'], 1, 'm')}, lap {lap}, "
             f"dwell {_fig(p['dwell_s'], 2, 's', none='unbounded (one circle covers)')} per lap",
             f"- expected coverage {p['covered_fraction']:.1%}, handoff slack "
             f"{_fig(p['handoff_slack_s'], 2, 's', none='unbounded (one circle covers)')}, "
             f"flown-radius margin {margin}"]
    if p.get("convoy_ground_alt_amsl_m") is not None:
        note = ground_note(p.get("convoy_ground_from", GROUND_GIVEN))
        lines.append(f"- convoy ground {_fig(p['convoy_ground_alt_amsl_m'], 1, 'm')} AMSL"
                     + (f" ({note})" if note else "")
                     + (f", launch {_fig(p['launch_alt_amsl_m'], 1, 'm')} AMSL" if p.get("launch_alt_amsl_m") is not None
                        else ""))
    return lines


def _table(head: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + ["| " + " | ".join(r) + " |" for r in rows]


def report_markdown(rep: dict) -> str:
    p = rep["planned"]
    lines = [f"# Dry run: {rep.get('scenario') or '(plan directory)'}", "",
             f"**{'PASS' if rep['passed'] else 'FAIL'}**", "",
             "## Plan", "", *_plan_lines(p), "",
             "### Options", "", *_table(["option", "value"], [list(r) for r in _option_rows(rep["options"])]),
             *_flown_lines(rep.get("flown")), *_in_flight_lines(rep), "", "## Upload", "",
             *_table(["aircraft", "sysid", "result", "attempts", "time s", "detail"],
                     [[u["aircraft"], str(u["sysid"]), u["status"], str(u["attempts"]), _fig(u["elapsed_s"], 2),
                       u["reason"] or u["holds"] or "-"] for u in rep["upload"]])]
    if "coverage" in rep:
        c = rep["coverage"]
        sp = c["entry_spacing_s"]
        est = c["continuous_from_s"]
        spacing = (f"{_fig(sp['min'], 2)}-{_fig(sp['max'], 2, 's')}" if sp.get("min") is not None
                   else "not measured, fewer than two entries")
        lines += ["", f"## Coverage, plan time {rep['window_s'][0]:.1f}-{rep['window_s'][1]:.1f} s", "",
                  (f"- continuous coverage established at {_fig(est, 1, 's')} after T0" if est is not None
                   else "- continuous coverage never established")
                  + f" (planned from {_fig(c['planned_continuous_from_s'], 1, 's')}; the window starts after a settle lap)",
                  f"- measured {c['covered_fraction']:.2%}, longest gap {_fig(c['longest_gap_s'], 2, 's')}, "
                  f"{len(c['gaps'])} gaps, smallest handoff overlap "
                  f"{_fig(c['min_handoff_overlap_s'], 2, 's', none='none (no handoff)')}",
                  f"- entry spacing {spacing} (planned {_fig(sp['planned'], 2, 's')})", "",
                  *_after_loss_lines(c.get("after_loss")),
                  f"- slots: common offset {_fig(rep['timing']['common_slot_offset_s'], 2, 's', signed=True)} from "
                  f"the timeline; handoff slack "
                  f"{_fig(rep['timing']['handoff_slack_s'], 2, 's', none='unbounded (one circle covers)')}",
                  *_skew_lines(rep), ""]
        rows = []
        for a in rep["aircraft"]:
            f = a.get("flown") or {}
            slot = "-" if a.get("slot_error_s") is None else \
                f"{_fig(a['slot_error_s'], 2, signed=True)} ({_fig(a.get('relative_slot_error_s'), 2, signed=True)})"
            radius = "-" if not f else \
                f"{_fig(f['mean_radius_m'], 2)} ({_fig(f['min_radius_m'], 2)}-{_fig(f['max_radius_m'], 2)})"
            cmd = f.get("commanded_radius_m")
            rows.append([a["aircraft"], slot, str(a.get("passes_in_window", "-")), _fig(a.get("mean_dwell_s"), 2),
                         radius, _fig(f.get("planned_radius_m"), 2), "-" if cmd is None else f"{float(cmd):g}",
                         f.get("direction") or "-", _fig(f.get("center_offset_m"), 2)])
        lines += _table(["aircraft", "slot error s (relative)", "passes", "dwell s", "flown radius m (min-max)",
                         "planned R m", "commanded m", "dir", "centre off m"], rows)
    lines += _swap_lines(rep.get("relief"))
    if rep.get("separation"):
        from convoy_mav.dryrun.separation import markdown_lines as separation_markdown
        lines += separation_markdown(rep)
    if rep.get("landing"):
        from convoy_mav.control.land import landing_markdown
        lines += landing_markdown(rep["landing"])
    if rep["failures"]:
        lines += ["", "## Failures", ""] + [f"- {x}" for x in rep["failures"]]
    return "\n".join(lines) + "\n"


def render_png(rep: dict, tracks_enu: dict[str, tuple], plan_doc: dict) -> bytes:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = plan_doc["sensor_radius_m"]
    t_from, t_to = rep["window_s"]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 6))
    ax1.add_patch(plt.Circle((0, 0), r, color="tab:orange", alpha=0.3, label="camera disk on convoy"))
    for a in plan_doc["aircraft"]:
        ax1.add_patch(plt.Circle((a["center_e_m"], a["center_n_m"]), a["radius_m"], fill=False, ls="--",
                                 color="grey"))
    for name, (t, e, n) in tracks_enu.items():
        k = t >= 0
        ax1.plot(e[k], n[k], lw=0.8, label=name)
        ax2.plot(t[k], np.hypot(e[k], n[k]), lw=0.8, label=name)
    ax1.set_aspect("equal")
    ax1.set_xlabel("east of convoy, m")
    ax1.set_ylabel("north of convoy, m")
    ax1.set_title("flown tracks (telemetry) and planned circles")
    ax1.legend(fontsize=7, loc="upper right")
    ax2.axhline(r, color="tab:orange", label=f"r = {r:.0f} m")
    ax2.axvspan(t_from, t_to, color="tab:green", alpha=0.08, label="coverage window")
    for g0, dur in rep.get("coverage", {}).get("gaps", []):
        ax2.axvspan(g0, g0 + dur, color="red", alpha=0.3)
    ax2.set_ylim(0, 4 * r)
    ax2.set_xlabel("time after T0, s")
    ax2.set_ylabel("distance to convoy, m")
    ax2.set_title(f"coverage {rep.get('coverage', {}).get('covered_fraction', 0):.1%} "
                  f"({'PASS' if rep['passed'] else 'FAIL'})")
    ax2.legend(fontsize=7, loc="upper right")
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return buf.getvalue()


def write_report(out_dir: Path, rep: dict, tracks_enu: dict[str, tuple], plan_doc: dict) -> None:
    atomic_write_text(out_dir / "report.json", json.dumps(rep, indent=2, default=_json_default) + "\n")
    atomic_write_text(out_dir / "report.md", report_markdown(rep))
    if tracks_enu:
        atomic_write_bytes(out_dir / "coverage.png", render_png(rep, tracks_enu, plan_doc))


def _json_default(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return str(v)
