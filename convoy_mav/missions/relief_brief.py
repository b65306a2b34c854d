"""The relief schedule of a plan (plan.json `relief`, `plan` output, relief.png): planner.relief
with the plan's own figures. Only when the scenario gives [aircraft] endurance_s and [plan]
watch_s.

- take-off -> on slot: the longest of the plan's flights (launch to its first convoy-disk
  entry, through the climb, the minimum hold, the leg and the join), plus PHASING_LAPS of hold;
- slot -> landed: the way home its mission carries (missions.landing: leave, transit at its own
  layer, the glide slope), flown at the planned airspeed, plus the flare;
- the overlap: one lap, so that the relief is measured on its slot before the relieved one leaves.
"""

from __future__ import annotations

import io
import math

from convoy_mav.planner.relief import ReliefError, ReliefPlan, relief_plan

PHASING_LAPS = 2.0    # laps of hold a relief is launched early by (to_slot_s)
FLARE_S = 20.0        # seconds from the glide slope's end to stopped (ArduPlane SITL: 55-76 m of float and roll)


def _home_s(plan, f) -> float:
    from convoy_mav.missions.landing import LAND_APPROACH_ALT_M, landing_route

    r = landing_route(plan, f)
    pts = [r.leave, r.transit, r.entry, r.approach, r.touchdown]
    d = sum(math.dist(a, b) for a, b in zip(pts, pts[1:]))
    climb = max(0.0, r.layer_m - LAND_APPROACH_ALT_M) / 3.0            # up to its layer at ~3 m/s
    return d / float(f.airspeed_mps) \
        + climb + FLARE_S


def relief_for(plan, fleet) -> ReliefPlan | None:
    """The plan's relief schedule, or None when the scenario asks for no watch length."""
    sc = plan.scenario
    endurance = getattr(sc.aircraft, "endurance_s", None)
    watch = getattr(sc.plan, "watch_s", None)
    if not endurance or not watch:
        return None
    from convoy_mav.missions.build import launch_interval_s

    flights = list(fleet.flights)
    # and the laps a relief may hold to phase onto the fleet's beat (control.release: the fleet flies
    # a few seconds off the timeline in common, and a hold moves a pass ~3 s a lap): on its slot by then
    to_slot = max(f.entry_times_s[0] - f.t_launch_s for f in flights) + PHASING_LAPS * float(plan.lap_s)
    home = max(_home_s(plan, f) for f in flights)
    interval = launch_interval_s(plan) or 30.0
    try:
        return relief_plan(slots=len(flights), endurance_s=float(endurance), watch_s=float(watch),
                           turnaround_s=float(sc.launch.turnaround_s), launch_interval_s=interval,
                           to_slot_s=to_slot, home_s=home, overlap_s=float(plan.lap_s))
    except ReliefError as exc:
        from convoy_mav.errors import PlanError

        raise PlanError(str(exc)) from None


def relief_doc(rp: ReliefPlan, names: list[str]) -> dict:
    """plan.json `relief`: the fleet the watch needs and every sortie (airframe, slot's aircraft
    name, times in s after T0)."""
    return {
        "airframes": rp.airframes, "slots": rp.slots, "reliefs": len(rp.reliefs()),
        "watch_start_s": round(rp.watch_start_s, 1), "watch_end_s": round(rp.watch_end_s, 1),
        "on_station_max_s": round(rp.on_station_max_s, 1), "turnaround_s": rp.turnaround_s,
        "airframes_on_average": round(rp.steady_airframes(), 2),
        "sorties": [{"airframe": f"A{s.airframe + 1}", "slot": names[s.slot], "launch_s": round(s.launch_s, 1),
                     "on_slot_s": round(s.on_slot_s, 1), "leave_s": round(s.leave_s, 1),
                     "land_s": round(s.land_s, 1),
                     "relieves": None if s.relieves is None else f"A{rp.sorties[s.relieves].airframe + 1}"}
                    for s in sorted(rp.sorties, key=lambda s: s.launch_s)],
    }


def relief_lines(rp: ReliefPlan, names: list[str], watch_s: float, endurance_s: float) -> list[str]:
    """The relief schedule in words (`plan`): the fleet, then one line per relief."""
    out = [f"relief     a {watch_s / 3600:.1f} h watch on {endurance_s / 60:.0f} min batteries "
           f"({rp.turnaround_s / 60:.0f} min turnaround): {rp.airframes} airframes for {rp.slots} slots "
           f"({rp.steady_airframes():.1f} on average), {len(rp.reliefs())} reliefs, each on its slot a lap "
           f"before the one it relieves leaves"]
    for a, b in rp.reliefs():
        out.append(f"           +{b.launch_s:6.0f} s  A{b.airframe + 1} launches, on {names[b.slot]}'s slot at "
                   f"+{b.on_slot_s:.0f} s; A{a.airframe + 1} leaves at +{a.leave_s:.0f} s, lands +{a.land_s:.0f} s")
    return out


def relief_png(rp: ReliefPlan, names: list[str], title: str) -> bytes:
    """One row per airframe, time across: to its slot, on the slot (its colour), home, turnaround."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    colors = ["tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"]
    fig = Figure(figsize=(11, 0.45 * rp.airframes + 1.8), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    m = 60.0
    for s in rp.sorties:
        y = s.airframe
        ax.broken_barh([(s.launch_s / m, (s.on_slot_s - s.launch_s) / m)], (y - 0.3, 0.6), color="0.75")
        ax.broken_barh([(s.on_slot_s / m, (s.leave_s - s.on_slot_s) / m)], (y - 0.3, 0.6),
                       color=colors[s.slot % len(colors)])
        ax.broken_barh([(s.leave_s / m, (s.land_s - s.leave_s) / m)], (y - 0.3, 0.6), color="0.45")
        ax.broken_barh([(s.land_s / m, rp.turnaround_s / m)], (y - 0.15, 0.3), color="0.9")
        ax.text((s.on_slot_s + s.leave_s) / 2 / m, y, names[s.slot], ha="center", va="center", fontsize=7)
    ax.axvline(rp.watch_start_s / m, color="k", lw=0.8, ls="--")
    ax.axvline(rp.watch_end_s / m, color="k", lw=0.8, ls="--")
    ax.set_yticks(range(rp.airframes), [f"A{i + 1}" for i in range(rp.airframes)])
    ax.invert_yaxis()
    ax.set_xlabel("minutes after the first take-off (grey: to the slot / home; light: turnaround; dashed: the watch)")
    ax.set_title(title)
    ax.grid(True, axis="x", lw=0.3)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    return buf.getvalue()
