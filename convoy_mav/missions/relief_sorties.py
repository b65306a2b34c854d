"""The relief sorties of a watch longer than a battery, as aircraft of the plan (issue 18).

planner.relief says who relieves whom and when; this writes each relief as an aircraft of
plan.json (its own vehicle, name `<slot>-<k>` for the k-th sortie on that slot, sysid after the
fleet's) that flies its slot's own flight whole laps later:

- the same take-off, climb, hold and leg, every time shifted by m flown laps of the circle, so
  its planned point on the circle is the slot's (control.schedule.Track) and `start` releases it
  from its hold by position into that slot like any crew-launched aircraft (control.release);
  m is the whole number of laps nearest the relief plan's launch whose take-off is at least half
  the crew's interval from every other take-off on the runway;
- on the circle one layer (missions.landing.vertical_step_m: the vertical minimum plus twice the
  altitude tolerance) above or below the aircraft it relieves (relief_layout), so relief and
  relieved fly the same slot apart by layer while both are there; the camera sees at least the
  planned disk from higher up. Its way home (from the leave point to its slot's home layer) is
  the slot's.

`start` sends the relieved one home once the relief has been measured on the slot for a lap
(control.relief). Each relief here is its own vehicle: re-flying a landed airframe (the relief
plan's airframes) is the crew's and not yet `start`'s.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from convoy_mav.missions.items import MissionItem


def sortie_name(slot: str, k: int) -> str:
    """The k-th sortie (1-based) flown on `slot`: the slot's own aircraft for k = 1."""
    return slot if k <= 1 else f"{slot}-{k}"


def raised_items(items: list[MissionItem], from_seq: int, alt_m: float, up_m: float) -> list[MissionItem]:
    """The mission with every item from `from_seq` on that flies at the circle's altitude
    `alt_m` (the join, the circle, the landing start and the leave point) `up_m` higher."""
    return [dataclasses.replace(it, z=it.z + up_m) if it.seq >= from_seq and abs(it.z - alt_m) < 0.01 else it
            for it in items]


@dataclass(frozen=True)
class ReliefSortie:
    """One relief as flown: its slot's flight `shift_s` later, its circle `up_m` higher."""

    index: int              # in ReliefPlan.sorties
    name: str
    slot: str
    k: int                  # the k-th sortie on the slot (2, 3, ...)
    relieves: str           # the sortie it takes the slot from
    airframe: str
    shift_s: float
    up_m: float


def relief_layout(rp, names: list[str], start_s: dict[str, float], lap_s: dict[str, float],
                  layer_up_m: float, runway_gap_s: float, hold_up_m: dict[str, float] | None = None
                  ) -> tuple[list[ReliefSortie], dict[int, str]]:
    """(the relief sorties, every sortie's name by its index in rp.sorties): each relief's whole
    laps of shift (nearest the relief plan's launch, the runway kept: see the module) and layer.
    `start_s` / `lap_s`: each slot's own launch and flown lap (s); `hold_up_m`: how far above the
    circle each slot's hold is (m).

    The layer: the relief flies its leg from its hold layer down (or up) to its circle layer, and
    must not pass through the layer of the aircraft it relieves on the way (the plan's check on
    the bundled watch: 32 m / 19.5 m near the join, descending from a hold 200 m up to the circle
    through the relieved's layer). So it takes the layer one step above the relieved's when its
    hold is higher than that (or the relieved flies the circle's own layer), else the circle's
    own layer, reached from a hold no higher than the relieved's."""
    runway = [float(start_s[n]) for n in names]
    count = {n: 0 for n in names}
    cur_up = {n: 0.0 for n in names}          # the layer (m above the circle's) each slot is flown at
    hold_up_m = hold_up_m or {}
    out: list[ReliefSortie] = []
    name_of: dict[int, str] = {}
    for i in sorted(range(len(rp.sorties)), key=lambda i: rp.sorties[i].launch_s):
        s = rp.sorties[i]
        slot = names[s.slot]
        count[slot] += 1
        name_of[i] = sortie_name(slot, count[slot])
        if s.relieves is None:
            continue
        start0, lap = float(start_s[slot]), float(lap_s[slot])
        m0 = round((s.launch_s - start0) / lap)
        m = next((k for k in (m0, m0 - 1, m0 + 1, m0 - 2, m0 + 2)
                  if all(abs(start0 + k * lap - t) >= runway_gap_s - 1e-6 for t in runway)), m0)
        runway.append(start0 + m * lap)
        lp = cur_up[slot]
        up = lp + layer_up_m if lp <= 0.0 or hold_up_m.get(slot, 0.0) > lp + 1e-6 else 0.0
        cur_up[slot] = up
        out.append(ReliefSortie(i, name_of[i], slot, count[slot], name_of[s.relieves], f"A{s.airframe + 1}",
                                m * lap, up))
    return out, name_of


def add_relief_sorties(doc: dict, missions: dict[str, list[MissionItem]], rp, names: list[str],
                       layer_up_m: float, runway_gap_s: float) -> dict[str, list[MissionItem]]:
    """Add every relief sortie of `rp` (planner.relief.ReliefPlan over the slots `names`) to the
    plan document `doc` (aircraft, schedule, crew brief, relief), in place; returns the relief
    sorties' missions by name."""
    by = {a["name"]: a for a in doc["aircraft"]}
    sched = {r["name"]: r for r in doc["schedule"]}
    laps = {}
    for n in names:
        entries = by[n]["timeline"]["entry_times_s"]
        laps[n] = float(entries[1]) - float(entries[0]) if len(entries) > 1 else float(doc["missions"]["lap_s"])
    hold_up = {n: max((float(e["alt_m"]) for e in by[n]["timeline"]["events"] if e["name"] == "staging_arrive"),
                      default=0.0) - float(by[n]["altitude_m"]) for n in names}
    reliefs, name_of = relief_layout(rp, names, {n: float(sched[n]["start_s"]) for n in names}, laps,
                                     layer_up_m, runway_gap_s, hold_up)
    sysid = max(int(a.get("sysid") or 0) for a in doc["aircraft"]) + 1
    out: dict[str, list[MissionItem]] = {}
    for rs in reliefs:
        name, slot, shift, up = rs.name, rs.slot, rs.shift_s, rs.up_m
        base, row0 = by[slot], sched[slot]
        alt = float(base["altitude_m"])
        ac = copy.deepcopy(base)
        ac.update(name=name, sysid=sysid, slot=slot, sortie=rs.k, relieves=rs.relieves,
                  airframe=rs.airframe, layer_up_m=up, altitude_m=alt + up,
                  altitude_amsl_m=float(base["altitude_amsl_m"]) + up, launch_s=round(float(row0["start_s"]) + shift, 3),
                  files={"waypoints": f"{name}.waypoints", "qgc_plan": f"{name}.plan"})
        tl = ac["timeline"]
        join_t = next((e["t_s"] for e in tl["events"] if e["name"] == "join"), None)
        for e in tl["events"]:
            if join_t is not None and e["t_s"] >= join_t and abs(e["alt_m"] - alt) < 0.01:
                e["alt_m"] = round(e["alt_m"] + up, 2)
            e["t_s"] = round(e["t_s"] + shift, 3)
        for it in tl["items"]:
            for k in ("start_s", "end_s"):
                if it.get(k) is not None:
                    it[k] = round(it[k] + shift, 3)
        tl["entry_times_s"] = [round(t + shift, 3) for t in tl["entry_times_s"]]
        doc["aircraft"].append(ac)
        row = dict(row0, name=name)
        for k in ("start_s", "release_s", "join_s", "first_entry_s"):
            if row.get(k) is not None:
                row[k] = round(float(row[k]) + shift, 3)
        doc["schedule"].append(row)
        crew = doc.get("crew")
        if crew:
            first = next(r for r in crew["launch"] if r["name"] == slot)
            crew["launch"].append(dict(first, name=name, sysid=sysid, launch_s=row["start_s"]))
            crew["launch"].sort(key=lambda r: r["launch_s"])
            crew["order"] = [r["name"] for r in crew["launch"]]
        join_seq = next(int(x["seq"]) for x in tl["items"] if x["role"] == "join")
        out[name] = raised_items(missions[slot], join_seq, alt, up)
        sysid += 1
    if "relief" in doc:
        # relief_doc lists the sorties by launch time: the order of name_of's keys
        for row, i in zip(doc["relief"]["sorties"], sorted(name_of, key=lambda i: rp.sorties[i].launch_s)):
            row["name"] = name_of[i]
            row["relieves_sortie"] = None if rp.sorties[i].relieves is None else name_of[rp.sorties[i].relieves]
    return out


class ShiftedFlight:
    """A relief's flight for the separation check: its slot's timeline.Flight `shift_s` later,
    climbing along the leg to a circle `up_m` higher; not judged after `leave_s` (its way home
    is the landing's to check: control.land, and the dry run measures it)."""

    TIMES = ("t_launch_s", "t_takeoff_done_s", "t_departure_s", "t_arrive_s", "t_exit_s", "t_join_s")

    def __init__(self, base, name: str, shift_s: float, up_m: float, leave_s: float = math.inf):
        self.base, self.name, self.shift_s, self.up_m, self.leave_s = base, name, shift_s, up_m, leave_s
        self.launch, self.departure = base.launch, base.departure
        for k in self.TIMES:
            setattr(self, k, float(getattr(base, k)) + shift_s)
        self.entry_times_s = [t + shift_s for t in base.entry_times_s]

    def position(self, t_s, wind):
        t = np.asarray(t_s, float)
        p = np.array(self.base.position(t - self.shift_s, wind), float)
        if self.up_m:
            leg = max(self.t_join_s - self.t_exit_s, 1e-6)
            p[..., 2] += self.up_m * np.clip((t - self.t_exit_s) / leg, 0.0, 1.0)
        return p


def relief_separation(plan, fleet, rp):
    """The plan's check for a watch with reliefs (missions.separation): every pair, in 3-D,
    from the first relief's launch to a lap after the last relief's first entry -- each relief
    climbing out, holding, released and joining its slot one layer apart from the aircraft it
    relieves, among the aircraft on the circle. An aircraft relieved is not judged after it
    leaves its slot (the plan's leave time)."""
    from convoy_mav.missions.build import launch_interval_s
    from convoy_mav.missions.landing import vertical_step_m
    from convoy_mav.missions.separation import (GROUND, closest_approaches, flight_phases,
                                                min_vertical_separation_m)

    names = [ap.name for ap in plan.aircraft]
    flights = {f.name: f for f in fleet.flights}
    laps = {n: (f.entry_times_s[1] - f.entry_times_s[0]) if len(f.entry_times_s) > 1 else fleet.lap_s
            for n, f in flights.items()}
    reliefs, name_of = relief_layout(rp, names, {n: flights[n].t_launch_s for n in names}, laps,
                                     vertical_step_m(plan), 0.5 * launch_interval_s(plan),
                                     {n: flights[n].transit_alt_m - flights[n].circle_alt_m for n in names})
    if not reliefs:
        return None
    leave = {name_of[i]: s.leave_s for i, s in enumerate(rp.sorties)}
    all_f = [ShiftedFlight(flights[n], n, 0.0, 0.0, leave.get(n, math.inf)) for n in names]
    all_f += [ShiftedFlight(flights[r.slot], r.name, r.shift_s, r.up_m, leave.get(r.name, math.inf)) for r in reliefs]
    t0 = min(r.shift_s + flights[r.slot].t_launch_s for r in reliefs)
    t1 = max(r.shift_s + (flights[r.slot].entry_times_s or [flights[r.slot].t_join_s])[0] for r in reliefs) + fleet.lap_s
    opts = fleet.options
    wind = (opts.wind_e_mps, opts.wind_n_mps)
    t = np.arange(t0, t1, 0.2)
    pos = np.stack([f.position(t, wind) for f in all_f])
    phase = np.stack([flight_phases(f, t) for f in all_f])
    for i, f in enumerate(all_f):
        phase[i][t > f.leave_s] = GROUND
    airborne = (phase != GROUND) & ((pos[:, :, 2] > 5.0) | (phase != "takeoff"))
    return closest_approaches(t, [f.name for f in all_f], pos, airborne, phase,
                              min_horizontal_m=opts.min_separation_m, min_vertical_m=min_vertical_separation_m(plan))
