"""Phase keeping on a shared circle keeps the aircraft's order (control.phase.reslot): an aircraft
far off its slot is re-slotted, not steered through its neighbour."""

from __future__ import annotations

import pytest

from convoy_mav.control.phase import reslot, slot_ahead_s

LAP_S = 33.6
SPACING_S = LAP_S / 6
SLOTS = {f"uav{i}": (i - 1) * SPACING_S for i in range(1, 7)}     # time behind uav1's slot


def test_aircraft_near_their_slots_keep_them_even_most_of_a_spacing_off():
    where = dict(SLOTS)
    assert reslot(where, SLOTS, LAP_S) == {n: n for n in SLOTS}
    where["uav3"] += 0.9 * SPACING_S          # late, but not past uav4
    where["uav5"] -= 0.9 * SPACING_S          # early, but not past uav4 either
    kept = reslot(where, SLOTS, LAP_S)
    assert kept == {n: n for n in SLOTS}
    ahead = slot_ahead_s(where, SLOTS, LAP_S, kept)
    assert ahead["uav3"] == pytest.approx(-0.9 * SPACING_S) and ahead["uav5"] == pytest.approx(0.9 * SPACING_S)


def test_an_aircraft_12_s_late_takes_the_slot_its_place_makes_its_own_and_the_ones_between_shift_up():
    where = dict(SLOTS)
    where["uav3"] += 12.0                      # 2.14 spacings late: just behind uav5
    kept = reslot(where, SLOTS, LAP_S)
    assert kept == {"uav1": "uav1", "uav2": "uav2", "uav3": "uav5", "uav4": "uav3", "uav5": "uav4", "uav6": "uav6"}
    ahead = slot_ahead_s(where, SLOTS, LAP_S, kept)
    # uav4 and uav5 each move up one spacing into the gap, uav3 closes 0.8 s: nobody passes anybody
    assert ahead["uav4"] == pytest.approx(-SPACING_S) and ahead["uav5"] == pytest.approx(-SPACING_S)
    assert ahead["uav3"] == pytest.approx(SLOTS["uav5"] - SLOTS["uav3"] - 12.0)
    assert all(ahead[n] == pytest.approx(0.0) for n in ("uav1", "uav2", "uav6"))
    # against its own slot it would have had to gain 12 s, overtaking uav5 and uav4
    order = sorted(where, key=where.get)
    assert order.index("uav3") > order.index("uav5") > order.index("uav4")


def test_the_order_round_the_circle_wraps_and_a_subset_reslots_among_its_own_slots():
    where = {"uav1": SLOTS["uav1"], "uav2": SLOTS["uav2"], "uav6": SLOTS["uav6"] + SPACING_S * 1.2}   # uav6 past uav1 (wrap)
    slots = {n: SLOTS[n] for n in where}
    kept = reslot(where, slots, LAP_S)
    assert sorted(kept.values()) == sorted(where)              # a bijection onto their own slots
    assert kept != {n: n for n in where}
    assert reslot({"uav1": 3.0}, {"uav1": 0.0}, LAP_S) == {"uav1": "uav1"}
