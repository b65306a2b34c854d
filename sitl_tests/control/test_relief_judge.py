"""When a relieved aircraft may leave (control.relief.ReliefJudge), and the relief's layer
(missions.relief_sorties.relief_layout): pure."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from convoy_mav.control.relief import ReliefJudge, Swap
from convoy_mav.missions.relief_sorties import relief_layout
from convoy_mav.planner.relief import relief_plan

LAP = 33.0


def _judge(tol=1.0):
    return ReliefJudge(Swap("uav1", "uav1-2", "uav1", 800.0), tolerance_s=tol, hold_s=LAP)


def test_the_relieved_leaves_after_a_whole_lap_of_the_relief_on_its_slot():
    j = _judge()
    t = 800.0
    went = None
    while t < 900.0 and went is None:
        if j.update(t, 0.4, True):
            went = t
        t += 0.5
    assert went is not None and abs(went - 833.0) < 0.6
    assert j.swap.on_slot_s == 800.0
    assert not j.update(t, 0.4, True) or j.swap.leave_s is None     # decided once; start sends it


def test_a_break_off_the_slot_or_off_the_circle_starts_the_lap_again():
    j = _judge()
    for k in range(40):                      # 20 s on the slot
        assert not j.update(800.0 + 0.5 * k, 0.2, True)
    assert not j.update(820.0, 1.6, True)    # 1.6 s off: beyond the 1 s tolerance
    assert not j.update(820.5, None, True)   # off its circle
    assert not j.update(821.0, 0.1, False)   # not settled
    ok = [t for t in (821.5 + 0.5 * k for k in range(80)) if j.update(t, 0.1, True)]
    assert ok and abs(ok[0] - (821.5 + LAP)) < 0.6 and j.swap.on_slot_s == 821.5


def test_no_lap_is_long_enough_when_the_relief_never_gets_within_tolerance():
    j = _judge(tol=0.5)
    assert not any(j.update(800.0 + 0.5 * k, 0.8, True) for k in range(400))
    assert j.swap.on_slot_s is None


@settings(max_examples=60, deadline=None)
@given(slots=st.integers(2, 6), holds=st.lists(st.sampled_from([0.0, 40.0, 80.0, 120.0, 200.0]), min_size=6, max_size=6),
       endurance=st.floats(1300.0, 2400.0), watch=st.floats(1800.0, 7200.0))
def test_a_relief_never_passes_through_the_layer_of_the_aircraft_it_relieves(slots, holds, endurance, watch):
    # its leg runs from its hold's layer to its circle layer: the relieved one's layer must not lie
    # strictly between the two (ArduPlane slopes the height along the leg, reaching it near the join)
    rp = relief_plan(slots=slots, endurance_s=endurance, watch_s=watch, turnaround_s=600.0, launch_interval_s=30.0,
                     to_slot_s=400.0, home_s=500.0, overlap_s=LAP)
    names = [f"uav{i + 1}" for i in range(slots)]
    hold = dict(zip(names, holds))
    reliefs, _ = relief_layout(rp, names, {n: 30.0 * i for i, n in enumerate(names)}, {n: LAP for n in names},
                               40.0, 15.0, hold)
    layer = {n: 0.0 for n in names}
    for r in reliefs:
        lp, h, up = layer[r.relieves], hold[r.slot], r.up_m
        assert abs(up - lp) >= 40.0 - 1e-9                            # a layer apart while both fly it
        assert not (min(h, up) < lp < max(h, up)), (h, lp, up)
        assert abs(r.shift_s / LAP - round(r.shift_s / LAP)) < 1e-9   # whole laps: the slot's own phase
        layer[r.name] = up
