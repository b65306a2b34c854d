"""The relief sorties of a watch longer than a battery, as aircraft of the plan (issue 18).

planner.relief says who relieves whom and when; this writes each relief as an aircraft of
plan.json (its own vehicle, name `<slot>-<k>` for the k-th sortie on that slot, sysid after the
fleet's) that flies its slot's own flight whole laps later:

- the same take-off, climb, hold and leg, every time shifted by m flown laps of the circle, so
  its planned point on the circle is the slot's (control.schedule.Track) and `start` releases it
  from its hold by position into that slot like any crew-launched aircraft (control.release);
  m is the whole number of laps nearest the relief plan's launch whose take-off is at least half
  the crew's interval from every other take-off on the runway;
- on the circle one layer up (missions.landing.vertical_step_m: the vertical minimum plus twice
  the altitude tolerance) every second sortie of a slot, so relief and relieved fly the same
  slot apart by layer while both are there; the camera sees at least the planned disk from
  higher up. Its way home (from the leave point up to its slot's home layer) is the slot's.

`start` sends the relieved one home once the relief has been measured on the slot for a lap
(control.relief). Each relief here is its own vehicle: re-flying a landed airframe (the relief
plan's airframes) is the crew's and not yet `start`'s.
"""

from __future__ import annotations

import copy
import dataclasses

from convoy_mav.missions.items import MissionItem


def sortie_name(slot: str, k: int) -> str:
    """The k-th sortie (1-based) flown on `slot`: the slot's own aircraft for k = 1."""
    return slot if k <= 1 else f"{slot}-{k}"


def raised_items(items: list[MissionItem], from_seq: int, alt_m: float, up_m: float) -> list[MissionItem]:
    """The mission with every item from `from_seq` on that flies at the circle's altitude
    `alt_m` (the join, the circle, the landing start and the leave point) `up_m` higher."""
    return [dataclasses.replace(it, z=it.z + up_m) if it.seq >= from_seq and abs(it.z - alt_m) < 0.01 else it
            for it in items]


def add_relief_sorties(doc: dict, missions: dict[str, list[MissionItem]], rp, names: list[str],
                       layer_up_m: float, runway_gap_s: float) -> dict[str, list[MissionItem]]:
    """Add every relief sortie of `rp` (planner.relief.ReliefPlan over the slots `names`) to the
    plan document `doc` (aircraft, schedule, crew brief, relief), in place; returns the relief
    sorties' missions by name."""
    by = {a["name"]: a for a in doc["aircraft"]}
    sched = {r["name"]: r for r in doc["schedule"]}
    runway = [float(r["start_s"]) for r in doc["schedule"]]
    count = {n: 0 for n in names}
    sysid = max(int(a.get("sysid") or 0) for a in doc["aircraft"]) + 1
    out: dict[str, list[MissionItem]] = {}
    name_of: dict[int, str] = {}
    order = sorted(range(len(rp.sorties)), key=lambda i: rp.sorties[i].launch_s)
    for i in order:
        s = rp.sorties[i]
        slot = names[s.slot]
        count[slot] += 1
        name = sortie_name(slot, count[slot])
        name_of[i] = name
        if s.relieves is None:
            continue
        base, row0 = by[slot], sched[slot]
        entries = base["timeline"]["entry_times_s"]
        lap = float(entries[1]) - float(entries[0]) if len(entries) > 1 else float(doc["missions"]["lap_s"])
        start0 = float(row0["start_s"])
        m0 = round((s.launch_s - start0) / lap)
        # the whole laps nearest the relief plan's launch that keep the runway (one take-off at a time)
        m = next((k for k in (m0, m0 - 1, m0 + 1, m0 - 2, m0 + 2)
                  if all(abs(start0 + k * lap - t) >= runway_gap_s - 1e-6 for t in runway)), m0)
        shift = m * lap
        runway.append(start0 + shift)
        up = layer_up_m if count[slot] % 2 == 0 else 0.0
        alt = float(base["altitude_m"])
        ac = copy.deepcopy(base)
        ac.update(name=name, sysid=sysid, slot=slot, sortie=count[slot], relieves=name_of[s.relieves],
                  airframe=f"A{s.airframe + 1}", layer_up_m=up, altitude_m=alt + up,
                  altitude_amsl_m=float(base["altitude_amsl_m"]) + up, launch_s=round(start0 + shift, 3),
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
        out[name] = [dataclasses.replace(it) for it in raised_items(missions[slot], join_seq, alt, up)]
        sysid += 1
    if "relief" in doc:
        # relief_doc lists the sorties by launch time: the same order as `order`
        for row, i in zip(doc["relief"]["sorties"], order):
            row["name"] = name_of[i]
            row["relieves_sortie"] = None if rp.sorties[i].relieves is None else name_of[rp.sorties[i].relieves]
    return out
