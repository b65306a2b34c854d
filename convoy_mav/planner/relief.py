"""A watch longer than a battery: who relieves whom, and how many airframes that takes (pure).

The paper's N aircraft cover the convoy for all time; a real one flies `endurance_s` from take-off
to landing (reserve included). Each slot on the circle is therefore flown by a chain of sorties:
the relieving aircraft is on the slot `overlap_s` before the one it relieves leaves it (so the
convoy never loses that slot), and the relieved one flies home and lands. Landed, an airframe is
ready again `turnaround_s` later (battery swapped). One runway: launches are at least the crew's
interval apart, and no launch or landing is within half an interval of another (control.runway).

Times are seconds since T0 (the first take-off). `to_slot_s` is take-off -> on its slot (climb,
the minimum hold, the leg and the join); `home_s` is leaving the slot -> landed.

Sortie length: a sortie launched at L must leave its slot by L + endurance - home. Its relief is
launched so that it is on the slot overlap before that, or earlier when the runway is taken.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Sortie:
    airframe: int          # 0-based: which physical aircraft (it flies several sorties)
    slot: int              # 0-based slot on the circle (the plan's entry order)
    launch_s: float
    on_slot_s: float
    leave_s: float         # leaves its slot (relieved, or the watch is over)
    land_s: float
    relieves: int | None   # index in ReliefPlan.sorties of the sortie it takes the slot from

    @property
    def ready_s(self) -> float:
        return self.land_s


@dataclass(frozen=True)
class ReliefPlan:
    slots: int
    airframes: int
    sorties: tuple[Sortie, ...]
    watch_start_s: float   # every slot flown from here
    watch_end_s: float
    on_station_max_s: float    # the longest a sortie can keep its slot: endurance - to_slot - home
    turnaround_s: float

    def reliefs(self) -> list[tuple[Sortie, Sortie]]:
        """(relieved, relieving) pairs in time order."""
        return sorted(((self.sorties[s.relieves], s) for s in self.sorties if s.relieves is not None),
                      key=lambda p: p[1].on_slot_s)

    def steady_airframes(self) -> float:
        """Airframes a never-ending watch needs on average: an airframe's cycle (a sortie, then
        the turnaround) keeps one slot for at most on_station_max_s of it."""
        return self.slots * self.cycle_s / self.on_station_max_s if self.on_station_max_s > 0 else math.inf

    @property
    def cycle_s(self) -> float:
        """The longest sortie (take-off to landing) plus the turnaround, seconds."""
        return max(s.land_s - s.launch_s for s in self.sorties) + self.turnaround_s


class ReliefError(ValueError):
    """The watch cannot be kept with these figures (field named in the message)."""


def relief_plan(*, slots: int, endurance_s: float, watch_s: float, turnaround_s: float,
                launch_interval_s: float, to_slot_s: float, home_s: float, overlap_s: float,
                max_airframes: int = 200) -> ReliefPlan:
    """Every sortie of a watch of `watch_s` (from when every slot is first flown) over `slots`
    slots; see the module. The first `slots` sorties are the crew's launch, one every
    launch_interval_s in slot order; each relief takes the airframe ready first (a new one when
    none is), so `airframes` is the fleet the watch needs."""
    if slots < 1:
        raise ReliefError(f"slots: expected at least 1, got {slots}")
    on_max = endurance_s - to_slot_s - home_s
    if on_max <= overlap_s:
        raise ReliefError(f"aircraft.endurance_s: {endurance_s:g} s leaves {on_max:.0f} s on station after "
                          f"{to_slot_s:.0f} s to the slot and {home_s:.0f} s home; expected more than the "
                          f"{overlap_s:.0f} s a relief overlaps")
    gap = 0.5 * launch_interval_s
    runway: list[float] = []             # every take-off and landing so far

    def free(t: float) -> bool:
        return all(abs(t - u) >= gap - 1e-9 for u in runway)

    def latest_free(t: float) -> float:
        # the latest runway time at or before t: a relief launched late would overstay a battery
        for _ in range(4 * len(runway) + 2):
            if free(t):
                return t
            t = min(u for u in runway if abs(t - u) < gap - 1e-9) - gap
        return t

    sorties: list[Sortie] = []
    ready: list[float] = []              # per airframe, when it can launch again
    for k in range(slots):               # the crew's launch
        launch = k * launch_interval_s
        runway.append(launch)
        sorties.append(Sortie(k, k, launch, launch + to_slot_s, math.inf, math.inf, None))
        ready.append(math.inf)
    watch_start = max(s.on_slot_s for s in sorties)
    watch_end = watch_start + watch_s
    open_ = list(range(slots))           # the sortie now flying each slot
    last_leave = watch_end + (slots - 1) * launch_interval_s     # the watch ends one landing at a time
    while True:
        # the slot whose aircraft must leave soonest
        due = min(range(slots), key=lambda k: sorties[open_[k]].launch_s)
        cur = sorties[open_[due]]
        must_leave = cur.launch_s + endurance_s - home_s
        if must_leave >= last_leave:
            break
        want = must_leave - overlap_s - to_slot_s
        for _ in range(50):
            launch = latest_free(want)
            on = launch + to_slot_s
            land = latest_free_landing(on + overlap_s + home_s, runway + [launch], gap)
            excess = land - cur.launch_s - endurance_s       # a landing that waits for the runway
            if excess <= 1e-9:
                break
            want = launch - excess
        if launch <= cur.launch_s + 1e-9:
            # the runway is too busy: a relief pushed back past the launch of the sortie it relieves
            # would shorten every sortie after it
            raise ReliefError(f"launch.interval_s: {launch_interval_s:g} s between take-offs leaves no room on the "
                              f"runway to relieve {slots} slots every {on_max:.0f} s on station (each relief is a "
                              f"take-off and a landing, half an interval from any other)")
        frame = next((i for i, r in sorted(enumerate(ready), key=lambda x: x[1]) if r <= launch), None)
        if frame is None:
            if len(ready) >= max_airframes:
                raise ReliefError(f"launch.turnaround_s: more than {max_airframes} airframes would be needed")
            frame = len(ready)
            ready.append(math.inf)
        runway += [launch, land]
        # the relieved one leaves once the relief has been on the slot overlap_s
        sorties[open_[due]] = Sortie(cur.airframe, cur.slot, cur.launch_s, cur.on_slot_s, land - home_s, land,
                                     cur.relieves)
        ready[cur.airframe] = land + turnaround_s
        sorties.append(Sortie(frame, due, launch, on, math.inf, math.inf, open_[due]))
        ready[frame] = math.inf
        open_[due] = len(sorties) - 1
    # the watch is over: home one at a time, the oldest sortie first
    t = watch_end
    for k in sorted(range(slots), key=lambda k: sorties[open_[k]].launch_s):
        cur = sorties[open_[k]]
        land = latest_free_landing(t + home_s, runway, gap)
        runway.append(land)
        sorties[open_[k]] = Sortie(cur.airframe, cur.slot, cur.launch_s, cur.on_slot_s, land - home_s, land,
                                   cur.relieves)
        t = land - home_s + launch_interval_s
    return ReliefPlan(slots, len(ready), tuple(sorties), watch_start, watch_end, on_max, turnaround_s)


def latest_free_landing(t: float, runway: list[float], gap: float) -> float:
    """The first runway time at or after t at least gap from every other take-off and landing
    (a landing can wait in the air a little; its battery reserve is for this)."""
    for _ in range(4 * len(runway) + 2):
        close = [u for u in runway if abs(t - u) < gap - 1e-9]
        if not close:
            return t
        t = max(close) + gap
    return t
