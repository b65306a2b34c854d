"""Phase keeping by time (paper section IV: the i-th UAV enters the convoy circle at i*lap/N,
kept "by slowing down and speeding up with respect to the other UAVs"). Pure, no sockets.

Phase error is a time: ahead_s = seconds the aircraft is ahead of its planned point on its
circle (`schedule.Track.ahead_s`), from its angle about the centre of the circle it really FLIES
(`flown_angle`: the fitted centre, `circle.FlownCircle`), so an aircraft on a circle off the
plan's centre is not steered by the offset. The spacing is re-timed for the lap actually flown
(`fleet_lap_s`, then `Track.retime` on every aircraft at one instant). Keep-phase commands
v = v_plan * (1 - (ahead_s - ref_s) / horizon_s) within the aircraft's airspeed limits, ref_s
being the fleet's median error (`FleetReference`) or 0 for the plan's absolute clock;
`SpeedCommander` limits and orders the DO_CHANGE_SPEED commands on a lossy link.
"""

from __future__ import annotations

import math
import statistics
import threading
from dataclasses import dataclass

from convoy_mav.control.circle import FlownCircle
from convoy_mav.control.schedule import AircraftTiming

TWO_PI = 2.0 * math.pi


def flown_angle(east_m: float, north_m: float, fit: FlownCircle | None) -> float:
    """Angle (rad, ENU, [0, 2pi)) of a position (metres about the planned centre) about the
    flown circle's centre (the planned centre while nothing is measured)."""
    ce, cn = (fit.center_east_m, fit.center_north_m) if fit is not None else (0.0, 0.0)
    return math.atan2(north_m - cn, east_m - ce) % TWO_PI


def fleet_lap_s(measured_laps_s: list[float], planned_lap_s: float, min_change: float = 0.005) -> float | None:
    """The lap to re-time the fleet's spacing to: the median lap measured on the aircraft's
    steady circles (one circle per plan, so one lap: the median is robust to one aircraft still
    settling), or None when there is none or it is within `min_change` (relative) of the lap
    the tracks already use."""
    laps = [x for x in measured_laps_s if x > 0 and math.isfinite(x)]
    if not laps:
        return None
    lap = statistics.median(laps)
    return lap if abs(lap - planned_lap_s) > min_change * planned_lap_s else None


@dataclass
class _Sample:
    t_s: float          # the sample's own vehicle time, s after T0
    ahead_s: float
    joined_s: float     # first sample of the current uninterrupted stretch on the circle


class FleetReference:
    """The fleet's timing reference for phase keeping (paper section IV: spacing is kept "with
    respect to the other UAVs", so what matters is each aircraft's error against the others).

    Only aircraft that are *settled* count: on their circle for at least `settle_s` without a
    break. Right after a join the aircraft is still turning onto the circle (ahead_s from its
    angle is meaningless then), and an aircraft that joined a lap late wraps to an error of
    either sign; letting it into the median would steer early joiners against it.
    Only *fresh* samples count: an aircraft whose GLOBAL_POSITION_INT has not come through for
    more than `stale_s` (lossy link, or its stream rate request was lost) would pull the median
    towards where it was, not where it is.
    The reference exists only with at least `min_aircraft` settled fresh aircraft (2: one alone
    has no "other UAVs"); until then no aircraft is corrected (it flies the planned airspeed), so
    the first aircraft to join is not driven by the plan's absolute clock and then against a
    reference that jumps as the others arrive."""

    def __init__(self, settle_s: float, stale_s: float, min_aircraft: int = 2):
        self.settle_s, self.stale_s, self.min_aircraft = settle_s, stale_s, min_aircraft
        self._last: dict[str, _Sample] = {}

    def update(self, name: str, t_s: float, ahead_s: float | None) -> None:
        """A new sample (ahead_s None: not on its circle, which ends the settled stretch)."""
        if ahead_s is None:
            self._last.pop(name, None)
            return
        prev = self._last.get(name)
        joined = prev.joined_s if prev is not None and t_s - prev.t_s <= self.stale_s else t_s
        self._last[name] = _Sample(t_s, ahead_s, joined)

    def settled(self, name: str, now_s: float) -> bool:
        s = self._last.get(name)
        return s is not None and now_s - s.t_s <= self.stale_s and s.t_s - s.joined_s >= self.settle_s

    def reference_s(self, now_s: dict[str, float]) -> float | None:
        """Median ahead_s of the settled fresh aircraft (`now_s`: each one's vehicle time after
        T0), or None while fewer than min_aircraft qualify."""
        on = [s.ahead_s for n, s in self._last.items() if n in now_s and self.settled(n, now_s[n])]
        return statistics.median(on) if len(on) >= self.min_aircraft else None


class SpeedCommander:
    """One aircraft's DO_CHANGE_SPEED commands: at most one in flight (a retried older command
    must not land after a newer one), at most one per `min_interval_s` of vehicle time, and each
    step at most `max_step_mps` from the last one sent (rate limit: phase keeping nudges the
    airspeed; a single noisy sample must not slam it from limit to limit). A command that is
    never acknowledged on a lossy link is not fatal: the next sample sends the speed again."""

    def __init__(self, a: AircraftTiming, min_interval_s: float, max_step_mps: float):
        self.a, self.min_interval_s, self.max_step_mps = a, min_interval_s, max_step_mps
        self.sent_mps: float = a.airspeed_mps        # what the aircraft flies (believed)
        self.changed = False                          # any command accepted
        self.last_t_s = -1e9
        self.busy = False
        self.failures = 0
        self.lock = threading.Lock()

    def next_mps(self, want_mps: float, t_s: float) -> float | None:
        """The speed to send now towards `want_mps`, or None (nothing to send now)."""
        with self.lock:
            if self.busy or t_s - self.last_t_s < self.min_interval_s or abs(want_mps - self.sent_mps) < 0.2:
                return None
            step = max(-self.max_step_mps, min(self.max_step_mps, want_mps - self.sent_mps))
            self.busy, self.last_t_s = True, t_s
            return round(self.sent_mps + step, 1)

    def done(self, v_mps: float, ok: bool) -> None:
        with self.lock:
            self.busy = False
            if ok:
                self.sent_mps, self.changed = v_mps, True
            else:
                self.failures += 1
                self.last_t_s = -1e9      # try again at the next sample


def phase_speed_mps(a: AircraftTiming, ahead_s: float, horizon_s: float, deadband_s: float) -> float:
    """Airspeed that removes `ahead_s` of timing error over about `horizon_s`, within limits
    (paper section IV: keep the entry spacing by slowing down and speeding up)."""
    dt = ahead_s if abs(ahead_s) > deadband_s else 0.0
    v = a.airspeed_mps * (1.0 - dt / horizon_s)
    return round(min(a.airspeed_max_mps, max(a.airspeed_min_mps, v)), 1)


def reslot(behind_s: dict[str, float], slots_behind_s: dict[str, float], lap_s: float,
           held: dict[str, str] | None = None) -> dict[str, str]:
    """Which slot each aircraft on one shared circle keeps: {aircraft: slot}.

    Aircraft on one circle at one altitude cannot pass each other, so phase keeping must never
    ask one to: an aircraft far off its own slot (joined late, launched late) that would have to
    overtake or fall behind a neighbour to reach it is re-slotted instead. Positions are times
    along the circle behind one common reference point, modulo the lap: `behind_s` each
    aircraft's (where it is), `slots_behind_s` each slot's (where its point is; a slot is named
    by the aircraft the plan gave it, and there are as many slots as aircraft). Of the
    assignments that keep the aircraft's order round the circle (the N cyclic ones), the one
    `held` now (default: each aircraft its own slot) is kept whenever it is one of them;
    otherwise the one with the least sum of squared timing errors. Pure."""
    names = list(behind_s)
    if len(slots_behind_s) != len(names):
        raise ValueError(f"reslot: {len(names)} aircraft for {len(slots_behind_s)} slots")
    held = held or {n: n for n in names}
    if len(names) < 2 or lap_s <= 0:
        return {n: held.get(n, n) for n in names}
    ac = sorted(names, key=lambda n: behind_s[n] % lap_s)
    slots = sorted(slots_behind_s, key=lambda s: slots_behind_s[s] % lap_s)

    def err(a: str, s: str) -> float:
        return (slots_behind_s[s] - behind_s[a] + 0.5 * lap_s) % lap_s - 0.5 * lap_s

    best, best_cost = None, math.inf
    for r in range(len(names)):
        m = {a: slots[(j + r) % len(names)] for j, a in enumerate(ac)}
        if all(m[a] == held.get(a, a) for a in names):
            return m                      # the assignment held keeps the order: keep it
        cost = sum(err(a, s) ** 2 for a, s in m.items())
        if cost < best_cost:
            best, best_cost = m, cost
    return best


def slot_targets(own_place_s: dict[str, float], ahead_s: dict[str, float], held: dict[str, str],
                 slot_place_s: dict[str, float], shift_s: dict[str, float], lap_s: float
                 ) -> tuple[dict[str, str], dict[str, float]]:
    """One pass of phase keeping on a shared circle: (the slot each aircraft keeps, the seconds
    each is ahead of it). Places are times behind one common reference point (mod lap):
    `own_place_s` of each aircraft's own planned point (its `ahead_s` is measured against it),
    `slot_place_s` of every slot as planned, `shift_s` how much later than planned a slot is
    since the fleet was re-spaced (respace: keyed by slot, not by the aircraft in it). `held`:
    the slot each aircraft kept so far (an aircraft absent keeps its own). Only the slots these
    aircraft hold are flown, so an aircraft lost in a slot not its own leaves that slot, not its
    own, empty. Pure."""
    names = list(ahead_s)
    cur = {n: held.get(n, n) for n in names}
    behind = {n: own_place_s[n] - ahead_s[n] for n in names}
    slots = {s: (slot_place_s[s] + shift_s.get(s, 0.0)) % lap_s for s in cur.values()}
    kept = reslot(behind, slots, lap_s, cur)
    return kept, slot_ahead_s(behind, slots, lap_s, kept)


def slot_ahead_s(behind_s: dict[str, float], slots_behind_s: dict[str, float], lap_s: float,
                 slot_of: dict[str, str]) -> dict[str, float]:
    """Seconds each aircraft is ahead (+) of the slot it keeps (reslot), within half a lap."""
    return {a: (slots_behind_s[s] - behind_s[a] + 0.5 * lap_s) % lap_s - 0.5 * lap_s for a, s in slot_of.items()}


def respace(slots_behind_s: dict[str, float], lap_s: float) -> dict[str, float]:
    """The k slots still flown on one shared circle, spaced evenly again (lap / k apart): the
    shift (s, + later) of each slot, in the same order round the circle, with the rotation that
    moves no slot farther than it must (least largest shift). Pure.

    Why: with one aircraft gone the two beside its empty slot are two spacings apart and the
    convoy goes unwatched for part of every lap; k spaced evenly get the paper's best for k
    (continuous when k >= N, k x dwell / lap otherwise). Safe on the circle: the spacing between
    neighbours goes from what it was to lap / k, which is wider than any planned spacing, and
    phase keeping moves each at a rate that grows with its shift (proportional, equal airspeed
    limits), so no gap between neighbours narrows below the smaller of the two on the way."""
    names = sorted(slots_behind_s, key=lambda n: slots_behind_s[n] % lap_s)
    k = len(names)
    if k < 2 or lap_s <= 0:
        return {n: 0.0 for n in names}
    step = lap_s / k
    best, best_cost = None, math.inf
    for r in range(k):            # which slot is the first of the new even spacing
        order = names[r:] + names[:r]
        base = slots_behind_s[order[0]] % lap_s
        # each slot's place behind the first, unwrapped, against its even place
        u = [((slots_behind_s[n] - base) % lap_s) - i * step for i, n in enumerate(order)]
        c = (max(u) + min(u)) / 2.0           # the common shift that centres the moves
        shifts = {n: c - ui for n, ui in zip(order, u)}     # new place - old place
        cost = max(abs(x) for x in shifts.values())
        if cost < best_cost - 1e-9:
            best, best_cost = shifts, cost
    return best
