"""An aircraft that does not fly its slot: what the convoy then gets.

On the shared circle the K aircraft enter the convoy disk one entry spacing (lap / K) apart, each
watching it for the dwell. With some slots empty, the aircraft before an empty run of j slots
leaves the disk dwell after its entry and the next one enters (j + 1) spacings after it: the
convoy is unwatched for (j + 1) x spacing - dwell of every lap (if positive). The paper's bound
for k aircraft, however spaced, is k x dwell / lap (section IV: each sees the convoy for one
dwell per lap at most).
"""

from __future__ import annotations

from dataclasses import dataclass

from convoy_mav.planner.fleet import coverage


@dataclass(frozen=True)
class EmptySlots:
    flying: int               # aircraft flying their slots (k)
    planned: int              # aircraft planned (K)
    required: int             # the paper's N for continuous coverage
    gap_per_lap_s: float      # unwatched seconds per lap, slots kept as planned
    covered: float            # fraction of time watched, slots kept as planned
    bound: float              # the paper's best for k aircraft (k x dwell / lap, at most 1)

    def sentence(self) -> str:
        if self.gap_per_lap_s <= 0:
            return (f"flying {self.flying} of {self.planned} ({self.required} needed): the slots kept as "
                    f"planned still overlap, the convoy stays covered")
        s = (f"flying {self.flying} of {self.planned} ({self.required} needed): with the slots kept as planned "
             f"the convoy is unwatched {self.gap_per_lap_s:.1f} s of every lap ({100 * self.covered:.1f} % covered)")
        if self.flying >= self.required:
            return s + f"; {self.flying} spaced evenly would cover it (the paper's bound 100 %)"
        return s + f"; at best {100 * self.bound:.1f} % with {self.flying} (the paper's bound, k < N)"


def empty_slots(lap_s: float, dwell_s: float, planned: int, required: int,
                empty: set[int]) -> EmptySlots:
    """Coverage when the slots in `empty` (0-based, in entry order round the circle) are not
    flown and the others keep theirs; lap and dwell in seconds."""
    k = planned - len(empty)
    if k <= 0:
        return EmptySlots(0, planned, required, lap_s, 0.0, 0.0)
    spacing = lap_s / planned
    flown = [i for i in range(planned) if i not in empty]
    gap = 0.0
    for a, b in zip(flown, flown[1:] + [flown[0] + planned]):
        gap += max(0.0, (b - a) * spacing - dwell_s)
    gap = min(gap, lap_s)
    bound = coverage(k, lap_s, dwell_s).covered_fraction       # k evenly spaced: the paper's best
    return EmptySlots(k, planned, required, gap, 1.0 - gap / lap_s, bound)
