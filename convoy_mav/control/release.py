"""Release from the hold by position: each aircraft leaves its staging hold as it passes its exit
point E on the lap that makes its slot, whenever the crew launched it (pure; `control.fleet`
feeds it positions and sends what it decides).

Why: a hold released at a clock time lets the aircraft go wherever it is on the hold, so one
launched early or late flies a path to its join that no plan checked (ArduPlane SITL: two
aircraft passed 0 m apart at the join, bundled default launched one every 45 s, then released
on the clock). Leaving at E it flies the planned, deconflicted leg E -> J. The staging circle is
flown as wide as the protection circle (timeline.plan_flight), so its lap equals the circle's: a
pass of E at release_s + k * lap_s puts the aircraft on its slot k laps later than planned, the
same slot. What is left is the phase of the aircraft's passes against that beat, wrapped to half
a lap: the launch's error modulo a lap. While it holds, its airspeed is set to move its passes
onto the beat (slower by 18/22 takes 7 s a 33 s lap, faster by 24/22 takes 3 s); half a lap
before the target pass it flies the planned airspeed again, so the leg to J is flown as timed.
A pass still more than `release_tolerance_s` off the beat waits a lap more; after
`max_extra_laps` one within `safe_tolerance_s` goes (its neighbours on the circle still the
minimum apart) and phase keeping on the circle takes the rest; one farther off keeps holding.
In wind the hold is flown at an uneven angular rate: a position's time to E is integrated at the
groundspeed along the hold (Hold.time_to_go_s); timed as a uniform turn, the phase of an
aircraft on a hold in 6.5 m/s of wind swung +-3 s round each lap (lab cell rnd2026-01), and
the phasing chased it for laps.

Frame: ENU metres about the convoy, angles CCW from east; times in the aircraft's own vehicle
seconds after T0 (the schedule's clock).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

TWO_PI = 2.0 * math.pi


def wrap(x: float, period: float) -> float:
    """x wrapped to [-period/2, period/2)."""
    return (x + 0.5 * period) % period - 0.5 * period


@dataclass(frozen=True)
class Hold:
    """One aircraft's staging hold and release, from plan.json."""

    name: str
    center_e_m: float
    center_n_m: float
    radius_m: float             # as flown
    direction: int              # +1 CCW, -1 CW
    lap_s: float                # one staging lap as flown at the planned airspeed
    exit_e_m: float             # E, where the leg to the join begins
    exit_n_m: float
    release_s: float            # the planned pass of E (vehicle s after T0)
    staging_seq: int            # the hold's mission item
    release_seq: int            # the item made current to release it (the join waypoint)
    airspeed_mps: float         # planned (commanded) airspeed, and the range phase keeping may use
    airspeed_min_mps: float
    airspeed_max_mps: float
    beat_s: float = 0.0         # the slot's period: the protection circle's lap as flown (0: lap_s)
    wind_e_mps: float = 0.0     # the plan's wind (toward east / north, m/s) and true airspeed: in
    wind_n_mps: float = 0.0     # wind the hold is flown at an uneven angular rate (groundspeed
    tas_mps: float = 0.0        # V + W.t along the track), so a position's time to E is integrated

    def time_to_go_s(self, theta_rad: float, togo_rad: float, steps: int = 24) -> float:
        """Seconds from angle theta (about the hold's centre, CCW from east) to E, togo_rad ahead
        in the turn's sense, at the planned airspeed in the plan's wind, scaled so that a whole
        lap takes lap_s (the plan's lap as flown). Still air: togo / 2 pi of a lap."""
        w = math.hypot(self.wind_e_mps, self.wind_n_mps)
        if w < 0.05 or self.tas_mps <= w:
            return togo_rad / TWO_PI * self.lap_s

        def inv_gs(th: float) -> float:       # 1 / groundspeed along the tangent at th
            te, tn = -self.direction * math.sin(th), self.direction * math.cos(th)
            along = self.wind_e_mps * te + self.wind_n_mps * tn
            cross = self.wind_e_mps * tn - self.wind_n_mps * te
            return 1.0 / (along + math.sqrt(self.tas_mps ** 2 - cross ** 2))

        def arc(th0: float, dth: float, n: int) -> float:   # midpoint rule, angle units
            h = dth / n
            return sum(inv_gs(th0 + self.direction * (i + 0.5) * h) for i in range(n)) * h

        full = arc(0.0, TWO_PI, 4 * steps)
        n = max(2, int(steps * togo_rad / TWO_PI) + 2)
        return arc(theta_rad, togo_rad, n) / full * self.lap_s


@dataclass(frozen=True)
class Step:
    """What to do now: an airspeed to command (None: leave it), and whether to release."""

    speed_mps: float | None
    release: bool
    phase_error_s: float | None     # + the aircraft passes E later than the beat, - earlier
    target_s: float | None          # the beat (planned pass of E) it is aimed at


# how long after passing E a hold may still be let go (s): ~11 degrees of a 33 s lap, where
# leaving changes the leg to the join by a fraction of a second (timeline.EXIT_WINDOW_RAD)
MISSED_PASS_MAX_S = 1.0


class HoldRelease:
    """Phases one holding aircraft onto its beat and decides its release (see the module)."""

    def __init__(self, hold: Hold, *, release_tolerance_s: float = 0.5, phase_tolerance_s: float = 0.15,
                 release_window_s: float = 0.6, max_extra_laps: int = 6, min_arc_rad: float = math.pi / 2,
                 safe_tolerance_s: float | None = None):
        self.h = hold
        self.release_tolerance_s = release_tolerance_s
        # after max_extra_laps a pass this far off the beat goes too (the neighbours on the circle
        # are still the minimum apart); one farther keeps holding: never released into a neighbour
        self.safe_tolerance_s = max(release_tolerance_s, safe_tolerance_s or 0.0)
        self.phase_tolerance_s = phase_tolerance_s
        self.release_window_s = release_window_s
        self.max_extra_laps = max_extra_laps
        self.min_arc_rad = min_arc_rad
        self.k = 0                  # target beat: release_s + k * lap_s
        self.extra = 0              # laps waited beyond the first beat it could make
        self.released = False
        self._prev: tuple[float, float] | None = None     # (t_s, unwrapped angle) of the last sample
        self._arc = 0.0             # angle flown on the hold so far (rad)
        self._rate: float | None = None                   # measured angular rate (rad/s, signed)
        self._theta_e = math.atan2(hold.exit_n_m - hold.center_n_m, hold.exit_e_m - hold.center_e_m)
        self._sense = 0             # phasing: +1 faster, -1 slower, 0 none yet
        self._dt: float | None = None                     # vehicle seconds between looks
        self.phase_abs_s: float | None = None             # newest phase against the plan's beat
        self.settled = False                              # on the hold long enough to be judged
        self._last_pass: float | None = None

    def on_hold(self, e_m: float, n_m: float, seq: int | None) -> bool:
        """Flying its hold item, on the hold circle (within 30 % of its radius)."""
        d = math.hypot(e_m - self.h.center_e_m, n_m - self.h.center_n_m)
        return seq == self.h.staging_seq and abs(d - self.h.radius_m) <= 0.3 * self.h.radius_m

    def step(self, t_s: float, e_m: float, n_m: float, seq: int | None, offset_s: float = 0.0,
             beat_s: float | None = None, phase_of=None) -> Step:
        """One position sample (vehicle s after T0, ENU m); what to command. `offset_s`: the
        fleet's common offset from the plan's beats (fleet_offset_s): what every aircraft shares
        of the timeline's error is kept, not fought; only each one's own phase is removed.
        `beat_s`: the lap the fleet is measured to fly on its circle (None: the plan's): a slot
        recurs every circle lap, and a hold at another layer laps at another rate. `phase_of(t)`:
        seconds a pass of E at t is behind (+) the slot's own beat, from the slot's planned track
        on the circle as start re-times it (None: the plan's beats, release_s + k * beat)."""
        h = self.h
        if self.released or not self.on_hold(e_m, n_m, seq):
            self._prev = None
            self._arc = 0.0
            return Step(None, False, None, None)
        theta = math.atan2(n_m - h.center_n_m, e_m - h.center_e_m)
        prev_togo = None if self._prev is None else (h.direction * (self._theta_e - self._prev[1])) % TWO_PI
        if self._prev is not None and t_s > self._prev[0]:
            # how often it is looked at (a sped-up fleet is sampled coarsely in vehicle time)
            gap = t_s - self._prev[0]
            self._dt = gap if self._dt is None else max(0.8 * self._dt, gap)
            dth = wrap(theta - self._prev[1], TWO_PI)
            if dth * h.direction > 0:
                self._arc += abs(dth)
                rate = dth / (t_s - self._prev[0])
                # smoothed over ~a quarter of a second of samples: the rate at the speed flown now
                self._rate = rate if self._rate is None else 0.7 * self._rate + 0.3 * rate
        self._prev = (t_s, theta)
        # angle to go to E, in the turn's sense, and when it is passed
        togo = (h.direction * (self._theta_e - theta)) % TWO_PI
        omega = abs(self._rate) if self._rate else TWO_PI / h.lap_s
        t_pass = t_s + togo / omega           # when it passes E at the speed it flies now
        # its phase is where it is against the beat, timed at the planned rate: a position, not
        # a forecast at today's airspeed (which the phasing itself changes)
        beat = beat_s or h.beat_s or h.lap_s

        def phase_abs(t_pass_s: float) -> float:      # a pass of E at t against the plan's beat
            return wrap(phase_of(t_pass_s) if phase_of is not None else t_pass_s - h.release_s, beat)
        t_nom = t_s + h.time_to_go_s(theta, togo)
        self.phase_abs_s = phase_abs(t_nom)
        phase = wrap(self.phase_abs_s - offset_s, beat)
        beat0 = t_pass - phase                  # the (fleet's) beat this pass is nearest to
        target = max(beat0, h.release_s + offset_s)
        self.settled = self._arc >= self.min_arc_rad
        if not self.settled:
            # not yet settled on the hold: its rate and phase are not known well enough
            return Step(None, False, phase, target)
        # released on the first pass, at or after its planned one, that lands on the beat
        release = False
        # the last look before E: the next one may come after it (leaving up to ~10 deg before E
        # changes the leg to J by ~0.01 s, timeline.EXIT_WINDOW_RAD)
        window = max(self.release_window_s, 1.5 * (self._dt or 0.0))
        if togo / omega <= window and t_pass >= h.release_s + offset_s - self.release_tolerance_s:
            if abs(phase) <= self.release_tolerance_s or \
                    (self.extra >= self.max_extra_laps and abs(phase) <= self.safe_tolerance_s):
                release = True
            elif self._last_pass is None or t_pass - self._last_pass > 0.5 * h.lap_s:
                self.extra += 1          # this pass misses the beat: another lap of phasing
            self._last_pass = t_pass
        elif prev_togo is not None and togo > prev_togo + 1e-9 and prev_togo < math.pi:
            # E was passed since the last look and no look came within the window before it (a
            # ground loop stalled: 0.1 s of wall is 2.5 s of a fleet sped up 25x): leaving now,
            # `past` late, is still on the beat if that pass was; else it costs a whole lap
            past = h.lap_s - h.time_to_go_s(theta, togo)
            t_missed = t_s - past
            if past <= MISSED_PASS_MAX_S and t_missed >= h.release_s + offset_s - self.release_tolerance_s:
                ph = wrap(phase_abs(t_missed) - offset_s, beat)
                release = abs(ph + past) <= self.release_tolerance_s
                if not release and (self._last_pass is None or t_missed - self._last_pass > 0.5 * h.lap_s):
                    self.extra += 1
                    self._last_pass = t_missed
        if release:
            self.released = True
            return Step(None, True, phase, target)
        return Step(self._phasing_speed(phase, beat), False, phase, target)

    def _phasing_speed(self, phase: float, beat: float) -> float:
        """The airspeed that moves the passes onto the beat soonest: faster to make them `a`
        seconds earlier (a = phase mod lap), or slower to make them lap - a later, whichever
        takes less flight at the speed limit (kept once chosen unless the other gets much cheaper);
        proportional within a second of the beat."""
        h = self.h
        if abs(phase) <= self.phase_tolerance_s:
            self._sense = 0
            return h.airspeed_mps
        a = phase % beat
        up = h.airspeed_max_mps - h.airspeed_mps
        down = h.airspeed_mps - h.airspeed_min_mps
        t_fast = a * h.airspeed_mps / up if up > 0 else math.inf
        t_slow = (beat - a) * h.airspeed_mps / down if down > 0 else math.inf
        if self._sense == 0 or (self._sense > 0 and t_slow < 0.67 * t_fast) \
                or (self._sense < 0 and t_fast < 0.67 * t_slow):
            self._sense = 1 if t_fast <= t_slow else -1
        shift = a if self._sense > 0 else a - beat           # + earlier, - later (seconds)
        if abs(phase) < 1.0:
            shift = phase                                      # nearly there: the short way
        frac = max(-1.0, min(1.0, shift / 1.0))
        return h.airspeed_mps + (up if frac > 0 else down) * frac


# how much of the timeline's error common to the fleet the releases keep (seconds): the first
# aircraft released sets it, within this; beyond, it is phased back toward the plan
FLEET_OFFSET_MAX_S = 6.0


def fleet_offset_s(releases: dict[str, "HoldRelease"], offset_s: float | None) -> float:
    """The common offset every hold is phased to: the one the first release set, else the phase
    of the aircraft due first that is on its hold (clipped to FLEET_OFFSET_MAX_S), else 0."""
    if offset_s is not None:
        return offset_s
    due = sorted((r for r in releases.values() if not r.released and r.settled and r.phase_abs_s is not None),
                 key=lambda r: r.h.release_s)
    if not due:
        return 0.0
    return max(-FLEET_OFFSET_MAX_S, min(FLEET_OFFSET_MAX_S, due[0].phase_abs_s))


def holds_from_plan(plan: dict, airspeed_limits: dict[str, tuple[float, float]] | None = None) -> dict[str, Hold]:
    """Every aircraft's hold from plan.json (release timing: the schedule's release_s, release_seq
    and exit point; the staging circle as flown; the hold item from the timeline). Aircraft
    without a release (mission timing) are left out."""
    from convoy_mav.geo import earth_of, geodetic2enu

    earth = earth_of(plan)
    if (plan.get("missions") or {}).get("timing") != "release":
        return {}
    sched = {r["name"]: r for r in plan.get("schedule") or [] if "name" in r}
    opts = (plan.get("missions") or {}).get("options") or {}
    limits = airspeed_limits or {}
    out = {}
    for ac in plan.get("aircraft") or []:
        r, st = sched.get(ac.get("name")), ac.get("staging") or {}
        items = (ac.get("timeline") or {}).get("items") or []
        seq = next((int(it["seq"]) for it in items if it.get("role") == "staging"), None)
        if not r or r.get("release_s") is None or r.get("release_seq") is None or seq is None \
                or st.get("center_lat_deg") is None or not st.get("lap_s"):
            continue
        ce, cn, _ = geodetic2enu(float(st["center_lat_deg"]), float(st["center_lon_deg"]), 0.0,
                                 float(plan["convoy_lat_deg"]), float(plan["convoy_lon_deg"]), 0.0, earth=earth)
        v = float(ac["airspeed_mps"])
        lo, hi = limits.get(ac["name"], (0.9 * v, 1.1 * v))
        out[ac["name"]] = Hold(
            name=ac["name"], center_e_m=ce, center_n_m=cn,
            radius_m=float(st.get("flown_radius_m") or st["radius_m"]),
            direction=1 if ac.get("direction", plan.get("direction", "ccw")) == "ccw" else -1,
            lap_s=float(st["lap_s"]), exit_e_m=float(r["release_at_e_m"]), exit_n_m=float(r["release_at_n_m"]),
            release_s=float(r["release_s"]), staging_seq=seq, release_seq=int(r["release_seq"]),
            airspeed_mps=v, airspeed_min_mps=float(lo), airspeed_max_mps=float(hi),
            beat_s=float((plan.get("missions") or {}).get("lap_s") or plan.get("lap_s") or 0.0),
            wind_e_mps=float(opts.get("wind_e_mps") or 0.0), wind_n_mps=float(opts.get("wind_n_mps") or 0.0),
            tas_mps=float(ac.get("true_airspeed_mps") or v))
    return out
