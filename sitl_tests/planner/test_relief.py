"""Relief schedule (planner.relief): every slot flown through the watch, no battery overdrawn,
one runway, airframes turned around before they fly again."""

import math

import pytest
from hypothesis import given, settings, strategies as st

from convoy_mav.planner.relief import ReliefError, relief_plan


def check(p, *, endurance_s, turnaround_s, launch_interval_s, overlap_s):
    eps = 1e-6
    for s in p.sorties:
        assert s.land_s - s.launch_s <= endurance_s + eps, s          # never beyond a battery
        assert s.launch_s < s.on_slot_s <= s.leave_s < s.land_s
    for k in range(p.slots):
        chain = sorted((s for s in p.sorties if s.slot == k), key=lambda s: s.on_slot_s)
        assert chain[0].on_slot_s <= p.watch_start_s + eps
        assert chain[-1].leave_s >= p.watch_end_s - eps
        for a, b in zip(chain, chain[1:]):
            # the relief is on the slot overlap_s before the relieved one leaves it
            assert b.on_slot_s <= a.leave_s - overlap_s + eps, (k, a, b)
            assert p.sorties[b.relieves] == a
    for f in range(p.airframes):
        mine = sorted((s for s in p.sorties if s.airframe == f), key=lambda s: s.launch_s)
        for a, b in zip(mine, mine[1:]):
            assert b.launch_s >= a.land_s + turnaround_s - eps            # a fresh battery
    launches = sorted(s.launch_s for s in p.sorties)
    assert all(b - a >= 0.5 * launch_interval_s - eps for a, b in zip(launches, launches[1:]))
    runway = sorted([s.launch_s for s in p.sorties] + [s.land_s for s in p.sorties])
    assert all(b - a >= 0.5 * launch_interval_s - eps for a, b in zip(runway, runway[1:]))


def test_two_hour_watch_of_six_slots_on_forty_minute_batteries():
    # the case: 2 h watch, 40 min endurance (NPS ARSENL Zephyrs fly 45-50 min), the
    # bundled default's six slots, a crew that swaps a battery in 10 min
    kw = dict(endurance_s=2400.0, turnaround_s=600.0, launch_interval_s=30.0, overlap_s=33.0)
    p = relief_plan(slots=6, watch_s=7200.0, to_slot_s=360.0, home_s=250.0, **kw)
    check(p, **kw)
    assert len(p.reliefs()) >= 3 * 6                        # each slot relieved at least three times
    # each airframe's cycle (40 + 10 min) keeps a slot for at most 40 min - 6 min - 4 min:
    # 6 x 3000 / 1790 = 10.06 airframes on average; the waves of the crew's launch cost more
    assert p.steady_airframes() == pytest.approx(6 * 3000 / 1790, rel=1e-3)
    assert math.ceil(p.steady_airframes()) <= p.airframes <= 2 * 6


def test_a_watch_shorter_than_a_battery_needs_no_relief():
    p = relief_plan(slots=4, endurance_s=2700.0, watch_s=900.0, turnaround_s=600.0, launch_interval_s=40.0,
                    to_slot_s=300.0, home_s=200.0, overlap_s=30.0)
    assert p.airframes == 4 and p.reliefs() == []


def test_a_battery_too_short_for_the_trip_is_refused_naming_the_field():
    with pytest.raises(ReliefError, match="aircraft.endurance_s"):
        relief_plan(slots=2, endurance_s=500.0, watch_s=3600.0, turnaround_s=600.0, launch_interval_s=30.0,
                    to_slot_s=300.0, home_s=200.0, overlap_s=30.0)


@settings(max_examples=60, deadline=None)
@given(slots=st.integers(1, 7), endurance=st.floats(1500.0, 3600.0), watch=st.floats(600.0, 10800.0),
       turnaround=st.floats(0.0, 1800.0), interval=st.floats(30.0, 120.0), to_slot=st.floats(200.0, 600.0),
       home=st.floats(100.0, 400.0), overlap=st.floats(10.0, 90.0))
def test_any_watch_keeps_every_slot_within_the_batteries(slots, endurance, watch, turnaround, interval,
                                                         to_slot, home, overlap):
    kw = dict(endurance_s=endurance, turnaround_s=turnaround, launch_interval_s=interval, overlap_s=overlap)
    try:
        p = relief_plan(slots=slots, watch_s=watch, to_slot_s=to_slot, home_s=home, **kw)
    except ReliefError as exc:
        on_max = endurance - to_slot - home
        if "endurance_s" in str(exc):
            assert on_max <= overlap                          # a sortie could not even overlap its relief
        else:                                                 # the runway: a launch and a landing per relief
            assert "launch.interval_s" in str(exc) and slots * interval > 0.5 * (on_max - overlap), str(exc)
        return
    check(p, **kw)
