"""Re-spacing the slots still flown after an aircraft is lost (control.phase.respace): evenly
spaced, in the same order, and no two neighbours closer on the way than they were."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from convoy_mav.control.missing import empty_slots
from convoy_mav.control.phase import respace
from convoy_mav.planner.fleet import coverage

LAP = 33.05


def _slots(planned: int, empty: set[int], jitter: list[float] | None = None) -> dict[str, float]:
    j = jitter or [0.0] * planned
    return {f"uav{i + 1}": (i * LAP / planned + j[i]) % LAP for i in range(planned) if i not in empty}


def _gaps(pos: dict[str, float]) -> list[float]:
    p = sorted(v % LAP for v in pos.values())
    return [(b - a) % LAP for a, b in zip(p, p[1:] + p[:1])]


def test_six_less_one_become_five_evenly_spaced_and_cover_again():
    # the bundled default: 6 slots 5.5 s apart, dwell 8.18 s; uav3 lost
    slots = _slots(6, {2})
    shift = respace(slots, LAP)
    new = {n: slots[n] + shift[n] for n in slots}
    assert all(abs(g - LAP / 5) < 1e-9 for g in _gaps(new)), _gaps(new)
    # the two beside the empty slot move most (1.1 s each way), the one opposite not at all
    assert max(abs(x) for x in shift.values()) <= 2 * (LAP / 5 - LAP / 6) + 1e-9
    dwell = 8.18
    kept = empty_slots(LAP, dwell, 6, 6, {2})
    assert kept.gap_per_lap_s > 0           # kept as planned: 2.8 s unwatched every lap
    # five dwells of 8.18 s fill a 33 s lap: spaced evenly the five still cover it (the plan's
    # sixth is its margins' aircraft)
    assert coverage(5, LAP, dwell).covered_fraction == kept.bound == 1.0


def test_two_lost_of_six_re_space_to_the_paper_bound_for_four():
    dwell = 8.18
    shift = respace(_slots(6, {1, 4}), LAP)
    assert len(shift) == 4
    kept = empty_slots(LAP, dwell, 6, 6, {1, 4})
    assert kept.bound == coverage(4, LAP, dwell).covered_fraction
    assert abs(kept.bound - 4 * dwell / LAP) < 1e-9 and kept.covered < kept.bound


def test_a_spare_on_the_circle_makes_it_whole_again():
    # seven on the circle where six are needed: one lost, six re-spaced are continuous
    dwell = 8.18
    kept = empty_slots(LAP, dwell, 7, 6, {4})
    assert kept.gap_per_lap_s > 0           # two spacings of 4.7 s leave a gap
    shift = respace(_slots(7, {4}), LAP)
    assert len(shift) == 6 and coverage(6, LAP, dwell).covered_fraction == 1.0


@settings(max_examples=300, deadline=None)
@given(planned=st.integers(3, 9), data=st.data())
def test_order_kept_even_spacing_and_no_gap_narrows_on_the_way(planned, data):
    empty = set(data.draw(st.lists(st.integers(0, planned - 1), min_size=1, max_size=planned - 2, unique=True)))
    jitter = data.draw(st.lists(st.floats(-0.3, 0.3), min_size=planned, max_size=planned))
    slots = _slots(planned, empty, jitter)
    shift = respace(slots, LAP)
    k = len(slots)
    new = {n: slots[n] + shift[n] for n in slots}
    assert all(abs(g - LAP / k) < 1e-6 for g in _gaps(new))
    before = sorted(slots, key=lambda n: slots[n])
    after = sorted(new, key=lambda n: new[n] % LAP)
    # same cyclic order
    r = after.index(before[0])
    assert after[r:] + after[:r] == before
    # never farther than half the widest new-vs-old mismatch needs
    assert max(abs(x) for x in shift.values()) <= LAP / 2
    # moved proportionally (phase keeping's law), every gap stays at least min(old, new)
    old_gaps = _gaps(slots)
    for f in [i / 20 for i in range(21)]:
        mid = {n: slots[n] + f * shift[n] for n in slots}
        gaps = _gaps(mid)
        assert min(gaps) >= min(min(old_gaps), LAP / k) - 1e-6, (f, gaps, old_gaps)


def test_a_loss_in_a_slot_not_its_own_leaves_that_slot_empty_and_the_rest_even():
    # CI 2026-12-21: phase keeping had re-slotted the fleet (each aircraft one slot on: uav1 in
    # uav2's, ..., uav6 in uav1's) when uav3 was lost -- in uav4's slot. Steering by aircraft
    # name then aimed at the plan's slots of the five with the shifts of others (two 48.7 m apart
    # on the circle, coverage 88.7 %). The slots held are what is re-spaced and flown.
    from convoy_mav.control.phase import slot_targets
    names = [f"uav{i}" for i in range(1, 7)]
    place = {n: i * LAP / 6 for i, n in enumerate(names)}           # each slot's planned point
    held = {n: names[(i + 1) % 6] for i, n in enumerate(names)}     # one slot on
    flying = [n for n in names if n != "uav3"]
    kept_slots = {held[n]: place[held[n]] for n in flying}          # what the session re-spaces
    shift = respace(kept_slots, LAP)
    assert "uav4" not in shift and set(shift) == {held[n] for n in flying}
    # every aircraft exactly on its re-spaced slot: its error against its own planned point is
    # where the slot now is minus its own place
    target = {s: (kept_slots[s] + shift[s]) % LAP for s in shift}
    ahead = {n: ((place[n] - target[held[n]]) + 0.5 * LAP) % LAP - 0.5 * LAP for n in flying}
    kept, err = slot_targets({n: place[n] for n in flying}, ahead, held, place, shift, LAP)
    assert kept == {n: held[n] for n in flying}
    assert all(abs(e) < 1e-9 for e in err.values()), err
    # and the five are lap / 5 apart where they fly
    where = {n: place[n] - ahead[n] for n in flying}
    assert all(abs(g - LAP / 5) < 1e-9 for g in _gaps(where)), _gaps(where)
