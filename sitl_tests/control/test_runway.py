"""One runway: a late aircraft takes off when the runway is free (control.runway)."""

from hypothesis import given, settings, strategies as st

from convoy_mav.control.runway import RUNWAY_GAP_FRACTION, runway_times


def crew(n: int, interval_s: float) -> dict[str, float]:
    return {f"uav{i + 1}": interval_s * i for i in range(n)}


def test_late_into_the_next_slot_waits_for_the_runway():
    # rnd2026-02 on ArduPlane SITL: uav1 85 s late at an 82 s interval took off with uav2
    t = runway_times(crew(5, 82.0), {"uav1": 85.0}, 82.0)
    assert t["uav2"] == 82.0 and t["uav3"] == 164.0          # the on-time crew keeps its times
    assert t["uav1"] == 82.0 + 41.0                          # half an interval after uav2


def test_late_with_the_runway_free_takes_off_at_once():
    t = runway_times(crew(3, 59.0), {"uav2": 20.0}, 59.0)
    assert t == {"uav1": 0.0, "uav2": 79.0, "uav3": 118.0}


def test_all_together_is_left_alone():
    assert runway_times({"a": 0.0, "b": 0.0}, {"b": 3.0}, 0.0) == {"a": 0.0, "b": 3.0}


@settings(max_examples=300, deadline=None)
@given(n=st.integers(2, 8), interval=st.floats(30.0, 120.0),
       late=st.dictionaries(st.integers(0, 7), st.floats(0.5, 240.0), max_size=3))
def test_no_two_take_offs_closer_than_the_gap(n, interval, late):
    planned = crew(n, interval)
    delays = {f"uav{k + 1}": s for k, s in late.items() if k < n}
    t = runway_times(planned, delays, interval)
    times = sorted(t.values())
    assert all(b - a >= RUNWAY_GAP_FRACTION * interval - 1e-6 for a, b in zip(times, times[1:]))
    for name, s in t.items():
        assert s >= planned[name] + delays.get(name, 0.0) - 1e-9          # never earlier than asked
        if name not in delays:
            assert s == planned[name]                                     # on-time ones keep theirs
