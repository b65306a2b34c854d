"""Protection circles: where each UAV loiters and when it enters the convoy disk (section IV).

Each UAV flies an optimal convoy protection path (Fig. 4): a circle of radius R whose centre is
d = sqrt(R^2 - r^2) from the convoy, so it crosses the convoy circle at both ends of the convoy
diameter perpendicular to the centre direction and its inside arc is the globally optimal path
of Theorem 3.4 (length 2R*asin(r/R)). The UAVs space their entries evenly in time (section IV:
the i-th enters at i*lap/N).

Layouts:
- "shared": all UAVs on one circle, spaced in time; the paths never cross. In still air the
  spacing along the circle is the chord 2R*sin(pi/N).
- "rotated": one circle per UAV, centres spread evenly round the convoy (Fig. 4); circles cross,
  so crossing circles get different altitude layers.
When r >= R one circle of radius R centred on the convoy keeps it in view for ever (section II).

Frame: ENU metres from the convoy, angles CCW from east, radians; times in seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from convoy_mav.planner.wind import TWO_PI, CircleTrack, chord_half_angle, chord_timing

LAYOUTS = ("shared", "rotated")
DIRECTIONS = {"ccw": 1, "cw": -1}


@dataclass(frozen=True)
class Slot:
    """One UAV's circle and timing."""

    index: int
    center_e_m: float
    center_n_m: float
    radius_m: float
    direction: str             # "cw" | "ccw"
    layer: int                 # altitude layer (0 = base altitude)
    phase_rad: float           # angle about the centre at t = 0
    entry_offset_s: float      # first entry into the convoy disk after t = 0
    entry_e_m: float
    entry_n_m: float
    entry_theta_rad: float     # ground track heading at entry (CCW from east)
    dwell_s: float             # time inside the convoy disk per lap


@dataclass(frozen=True)
class ProtectionCircles:
    """The circles for k UAVs, with the timing figures that follow from them."""

    layout: str
    r_m: float
    R_m: float
    center_dist_m: float
    gamma_rad: float           # ENU bearing of the (first) circle centre seen from the convoy
    lap_s: float
    dwell_s: float             # the shortest per-aircraft dwell
    slack_s: float             # timing error each handoff tolerates (< 0: a gap of -slack_s)
    covered_fraction: float
    gap_s: float               # length of each gap per handoff (0 when covering)
    slots: tuple[Slot, ...]
    min_separation_m: float    # smallest 3-D distance between any two UAVs over a lap
    layer_spacing_m: float

    @property
    def n(self) -> int:
        return len(self.slots)

    @property
    def continuous(self) -> bool:
        return self.slack_s >= 0


def _tracks(layout: str, k: int, R: float, d: float, gamma: float, turn: int, V: float, we: float, wn: float):
    gammas = [gamma] * k if layout == "shared" else [gamma + TWO_PI * i / k for i in range(k)]
    return gammas, [CircleTrack(d * math.cos(g), d * math.sin(g), R, turn, V, we, wn) for g in gammas]


def _layers(layout: str, tracks: list[CircleTrack]) -> list[int]:
    """Greedy colouring: circles that cross (or touch) get different layers; shared = one layer."""
    if layout == "shared":
        return [0] * len(tracks)
    layers: list[int] = []
    for i, ti in enumerate(tracks):
        used = set()
        for j in range(i):
            tj = tracks[j]
            dc = math.hypot(ti.center_e_m - tj.center_e_m, ti.center_n_m - tj.center_n_m)
            if dc <= ti.radius_m + tj.radius_m:   # equal radii: concentric or crossing
                used.add(layers[j])
        layers.append(next(n for n in range(len(tracks)) if n not in used))
    return layers


def _schedule(dwells: list[float], lap_s: float) -> tuple[list[float], float]:
    """Entry offsets: each UAV enters `slack` before the previous one leaves; slack shared evenly."""
    k = len(dwells)
    slack = (sum(dwells) - lap_s) / k
    if abs(slack) <= 1e-9 * lap_s:
        slack = 0.0
    offsets = [0.0]
    for dw in dwells[:-1]:
        offsets.append(offsets[-1] + dw - slack)
    return offsets, slack


def protection_circles(r: float, R: float, k: int, *, airspeed_mps: float = 1.0,
                       direction: str = "ccw", layout: str = "shared", gamma_rad: float = 0.0,
                       wind_e_mps: float = 0.0, wind_n_mps: float = 0.0,
                       layer_spacing_m: float = 0.0, separation_samples: int = 360) -> ProtectionCircles:
    """Circles, phases and entry offsets for k UAVs.

    r: convoy circle radius (m); R: circle radius flown (m); gamma_rad: ENU bearing of the circle
    centre from the convoy (for "rotated", of the first circle); wind: air velocity (m/s).
    Entry offsets are spaced lap/k apart when all dwells are equal (shared layout, or still air);
    otherwise each UAV enters the same `slack_s` before its predecessor leaves.
    """
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
    if direction not in DIRECTIONS:
        raise ValueError(f"direction must be 'cw' or 'ccw', got {direction!r}")
    if k < 1:
        raise ValueError(f"need at least one aircraft, got k={k!r}")
    if not (r > 0 and R > 0):
        raise ValueError(f"radii must be positive, got r={r!r}, R={R!r}")
    turn = DIRECTIONS[direction]
    wide = r >= R
    if wide:
        layout = "shared"      # one circle on the convoy; nothing to rotate
        d = 0.0
    else:
        d = math.sqrt(R * R - r * r)
    gammas, tracks = _tracks(layout, k, R, d, gamma_rad, turn, airspeed_mps, wind_e_mps, wind_n_mps)
    lap = tracks[0].lap_s
    if wide:
        dwells = [math.inf] * k
        entries = [(gamma_rad % TWO_PI)] * k
        offsets = [i * lap / k for i in range(k)]
        slack = math.inf
    else:
        timings = [chord_timing(R, d, r, g, turn, airspeed_mps, wind_e_mps, wind_n_mps) for g in gammas]
        dwells = [t.dwell_s for t in timings]
        entries = [t.entry_phi_rad for t in timings]
        offsets, slack = _schedule(dwells, lap)
    layers = _layers(layout, tracks)
    slots = []
    for i, (trk, ent, off, dw, lay) in enumerate(zip(tracks, entries, offsets, dwells, layers)):
        # (r >= R: always inside; the "entry" is where slot 0 is at t = 0.)
        phase = trk.angle_after(ent, -off)
        ex, ey = trk.point(ent)
        slots.append(Slot(i, trk.center_e_m, trk.center_n_m, R, direction, lay, phase, off,
                          ex, ey, float(trk.track_theta(ent)) % TWO_PI, dw))
    frac = 1.0 if wide else min(1.0, sum(dwells) / lap)
    sep = _min_separation(tracks, slots, layers, layer_spacing_m, lap, separation_samples)
    return ProtectionCircles(layout, r, R, d, gamma_rad % TWO_PI, lap, min(dwells), slack, frac,
                             max(0.0, -slack), tuple(slots), sep, layer_spacing_m)


def _min_separation(tracks, slots, layers, layer_spacing_m, lap_s, samples) -> float:
    if len(tracks) < 2 or samples <= 0:
        return math.inf
    t = np.linspace(0.0, lap_s, samples, endpoint=False)
    pos = []
    for trk, s in zip(tracks, slots):
        a = trk.angles_at(s.phase_rad, t)
        pos.append(np.stack([trk.center_e_m + trk.radius_m * np.cos(a),
                             trk.center_n_m + trk.radius_m * np.sin(a),
                             np.full_like(a, layers[s.index] * layer_spacing_m)]))
    best = math.inf
    for i in range(len(pos)):
        for j in range(i + 1, len(pos)):
            best = min(best, float(np.min(np.linalg.norm(pos[i] - pos[j], axis=0))))
    return best


# --- robustness to the flown radius -------------------------------------------------------------

@dataclass(frozen=True)
class RadiusMargin:
    """Range of flown-radius error delta (flown = R + delta, same centre) that keeps coverage.

    delta_min_m <= 0 <= delta_max_m when the nominal plan covers; both None when it does not.
    The search stops at delta = -R/2 and at the radius where the circle no longer meets the disk.
    """

    delta_min_m: float | None
    delta_max_m: float | None


def _slack_at(circles: ProtectionCircles, radius_m: float, airspeed_mps: float,
              wind_e_mps: float, wind_n_mps: float) -> float:
    """Handoff slack (s) if every UAV flew `radius_m` about its planned centre, spacing kept by angle."""
    r, d, k = circles.r_m, circles.center_dist_m, circles.n
    beta = chord_half_angle(radius_m, d, r)
    if beta >= math.pi:
        return math.inf
    turn = DIRECTIONS[circles.slots[0].direction]
    dws, lap, seen = [], None, {}
    for s in circles.slots:
        g = math.atan2(s.center_n_m, s.center_e_m) if d > 0 else circles.gamma_rad
        key = round(g, 12)
        if key not in seen:   # the shared layout has one circle: time it once
            seen[key] = chord_timing(radius_m, d, r, g, turn, airspeed_mps, wind_e_mps, wind_n_mps)
        dws.append(seen[key].dwell_s)
        lap = seen[key].lap_s
    return (sum(dws) - lap) / k


def radius_margin(circles: ProtectionCircles, *, airspeed_mps: float, wind_e_mps: float = 0.0,
                  wind_n_mps: float = 0.0, tol_m: float = 0.01, min_slack_s: float = 0.0) -> RadiusMargin:
    """Flown-radius error range (m) over which the k UAVs still cover continuously.

    Real autopilots fly a concentric circle of a different radius (ArduPlane SITL flew 150 m
    commanded as 158-167 m). The UAVs are assumed to keep their spacing in angle (phase keeping),
    so in still air the condition is purely angular: the inside half-angle
    beta(R + delta) = acos(((R+delta)^2 + d^2 - r^2) / (2 (R+delta) d)) must stay >= pi/k.
    With min_slack_s > 0 the range is where each handoff still has that much timing slack.
    """
    R, r, d = circles.R_m, circles.r_m, circles.center_dist_m

    def f(delta: float) -> float:
        return _slack_at(circles, R + delta, airspeed_mps, wind_e_mps, wind_n_mps) - min_slack_s

    if r >= R:   # a circle centred on the convoy: covered while wholly inside the disk
        return RadiusMargin(-R, r - R)
    if f(0.0) < -1e-9 * circles.lap_s:
        return RadiusMargin(None, None)

    def edge(lo: float, hi: float) -> float:
        """lo covers, hi does not: bisect to the boundary."""
        while abs(hi - lo) > tol_m:
            mid = 0.5 * (lo + hi)
            if f(mid) >= 0:
                lo = mid
            else:
                hi = mid
        return lo

    # Upward: at R + delta >= d + r the circle no longer reaches the disk.
    top = d + r - R
    up = edge(0.0, top) if f(top - tol_m) < 0 else top
    # Downward: scan to where the circle would leave the disk, but no further than R/2 (a flown
    # circle far inside the commanded one is not a realistic tracking error).
    bottom = max(abs(d - r) + tol_m, 0.5 * R) - R
    grid = np.linspace(0.0, bottom, 41)
    down = bottom
    for a, b in zip(grid[:-1], grid[1:]):
        if f(b) < 0:
            down = edge(a, b)
            break
    return RadiusMargin(float(down), float(up))
