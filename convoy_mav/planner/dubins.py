"""Single-UAV optimal paths inside the convoy circle (paper section III), in closed form.

Frame: the paper's. Origin at the convoy centroid, x east, y north, heading theta counter-clockwise
from +x, radians; lengths in metres. Unit speed, so a path length is also a time in seconds at
1 m/s. The UAV is a Dubins vehicle of minimum turn radius R; the convoy circle has radius r < R.

The optimal path from an entry state is one of L, R, LR, RL (eq. 20, Theorem 3.3). A switch
obeys the switching law: the switching point lies on the line through the origin and the exit
point (Lemma 3.2), equivalently the heading at the switch mirrors the exit heading about the exit
radial (eq. 18). Every quantity below comes from circle-circle intersections and one quadratic,
never from a numerical search.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

TWO_PI = 2.0 * math.pi
ON_CIRCLE_TOL = 1e-6   # entry must be within 1e-6 * r of the convoy circle


@dataclass(frozen=True)
class State:
    """A Dubins state in the paper's frame: position (m) and heading theta (rad, CCW from east)."""

    x: float
    y: float
    theta: float


@dataclass(frozen=True)
class DwellResult:
    """The optimal path inside the convoy circle from one entry state.

    `dwell` is the path length inside the circle (m; equals seconds at unit speed). `switch_time`
    is the path length from entry to the switch (None for L or R). `switch_point` is the state at
    the switch (None without a switch). `exit_state` is where the path leaves the convoy circle.
    """

    sequence: str
    dwell: float
    switch_time: float | None
    switch_point: State | None
    exit_state: State
    entry_state: State


def _wrap(a: float) -> float:
    """Angle in [0, 2*pi)."""
    a = math.fmod(a, TWO_PI)
    return a + TWO_PI if a < 0 else a


def _wrap_pi(a: float) -> float:
    """Angle in (-pi, pi]."""
    a = _wrap(a)
    return a - TWO_PI if a > math.pi else a


def turn_center(x: float, y: float, theta: float, turn: int, R: float) -> tuple[float, float]:
    """Centre of the turning circle: turn=+1 is L (left, CCW), -1 is R (right, CW)."""
    return x - turn * R * math.sin(theta), y + turn * R * math.cos(theta)


def _circle_intersections(cx: float, cy: float, R: float, r: float) -> list[tuple[float, float]]:
    """Intersections of the circle (c, R) with the origin-centred circle of radius r."""
    d = math.hypot(cx, cy)
    if d == 0.0 or d > R + r or d < abs(R - r):
        return []
    a = (d * d + r * r - R * R) / (2.0 * d)          # distance from origin along o->c
    h2 = r * r - a * a
    h = math.sqrt(h2) if h2 > 0 else 0.0
    ux, uy = cx / d, cy / d
    return [(a * ux - h * uy, a * uy + h * ux), (a * ux + h * uy, a * uy - h * ux)]


def _arc_to(cx: float, cy: float, turn: int, px: float, py: float, qx: float, qy: float) -> float:
    """Angle swept turning `turn` about c from p to q, in [0, 2*pi)."""
    a0 = math.atan2(py - cy, px - cx)
    a1 = math.atan2(qy - cy, qx - cx)
    return _wrap(turn * (a1 - a0))


def _first_exit(x: float, y: float, theta: float, turn: int, r: float, R: float, on_circle: bool):
    """Follow a full turn from (x, y, theta) until it leaves the convoy circle.

    on_circle: the start is on the convoy circle (an entry), so its own intersection is skipped;
    otherwise the start is inside and the nearest intersection ahead is the exit.
    Returns (swept angle, exit State) or None if the arc never reaches the convoy circle
    (cannot happen from inside the disk when R > r, kept for safety).
    """
    cx, cy = turn_center(x, y, theta, turn, R)
    best = None
    for qx, qy in _circle_intersections(cx, cy, R, r):
        if on_circle and math.hypot(qx - x, qy - y) <= 1e-7 * r:
            continue     # the start point itself
        phi = _arc_to(cx, cy, turn, x, y, qx, qy)
        if not on_circle and phi > TWO_PI - 1e-9:
            phi = 0.0    # rounding put a start on the boundary just behind its own exit
        if best is None or phi < best[0]:
            best = (phi, State(qx, qy, theta + turn * phi))
    return best


def check_entry(x: float, y: float, theta: float, r: float, R: float) -> None:
    """Raise ValueError naming the failed condition unless (x, y, theta) is a feasible entry."""
    for name, v in (("r", r), ("R", R), ("x", x), ("y", y), ("theta", theta)):
        if not math.isfinite(v):
            raise ValueError(f"{name} must be finite, got {v!r}")
    if r <= 0 or R <= 0:
        raise ValueError(f"radii must be positive, got r={r!r}, R={R!r}")
    if r >= R:
        raise ValueError(f"the dwell problem needs r < R (a single UAV covers forever otherwise), "
                         f"got r={r!r} >= R={R!r}")
    rho = math.hypot(x, y)
    if abs(rho - r) > ON_CIRCLE_TOL * r:
        raise ValueError(f"entry point must lie on the convoy circle |(x, y)| = r within 1e-6*r: "
                         f"|(x, y)| = {rho!r}, r = {r!r}")
    # Feasible entry set (eq. 5): the heading must point into the circle, i.e. it makes more than
    # 90 degrees with the outward radial atan2(y, x). (Eq. 5 as printed has the inequality the
    # other way round, which describes an exit; the paper's own optimal entry states of eq. 23
    # satisfy this form.)
    rel = _wrap_pi(theta - math.atan2(y, x))
    if abs(rel) <= math.pi / 2:
        raise ValueError(f"entry heading must point into the convoy circle (feasible entry set, "
                         f"eq. 5): theta - atan2(y, x) = {rel!r} rad, expected |.| > pi/2")


def single_arc(x: float, y: float, theta: float, turn: int, r: float, R: float) -> float:
    """Length inside the circle of a pure L (turn=+1) or R (turn=-1) arc from an entry state.

    The arc inside the disk is the minor arc of the turning circle cut by the chord between the
    entry and its mirror image in the line origin-centre: length 2R*asin(chord/2R).
    """
    cx, cy = turn_center(x, y, theta, turn, R)
    c = math.hypot(cx, cy)
    half_chord = abs(cx * y - cy * x) / c
    return 2.0 * R * math.asin(min(1.0, half_chord / R))


def _switch_candidates(x, y, theta, turn1, r, R):
    """One-switch paths (first turn `turn1`, then the opposite) obeying the switching law.

    The switching point S lies on the first turning circle C1, the second circle C2 is tangent to
    C1 at S, so C2 = C1 + 2(S - C1). Lemma 3.2 puts S, the origin and the exit E on one line; the
    power of the origin with respect to C2 then gives OS * OE = |C2|^2 - R^2 with |OE| = r, and
    since |C2|^2 - R^2 = 2|S|^2 + R^2 - |C1|^2 (expand both about C1) this is the quadratic
    2w^2 -+ r*w + R^2 - |C1|^2 = 0 in w = |S| (sign: S on E's side of O or opposite). Each root gives up to two points S on C1; the ones reached before the first arc exits
    and whose second arc exits on the line O-S are the candidates.
    """
    c1x, c1y = turn_center(x, y, theta, turn1, R)
    c2sq = c1x * c1x + c1y * c1y
    phi_exit1 = single_arc(x, y, theta, turn1, r, R) / R
    out = []
    for sign in (1.0, -1.0):
        b = -sign * r
        disc = b * b - 8.0 * (R * R - c2sq)
        if disc < 0:
            continue
        for w in ((-b + math.sqrt(disc)) / 4.0, (-b - math.sqrt(disc)) / 4.0):
            # S strictly inside the disk: w = r would be the entry or the exit itself.
            if not (0.0 < w < r * (1.0 - 1e-9)):
                continue
            for sx, sy in _circle_intersections(c1x, c1y, R, w):
                phi1 = _arc_to(c1x, c1y, turn1, x, y, sx, sy)
                if not (1e-9 < phi1 < phi_exit1 * (1.0 - 1e-9)):
                    continue
                h = theta + turn1 * phi1
                nxt = _first_exit(sx, sy, h, -turn1, r, R, on_circle=False)
                if nxt is None:
                    continue
                phi2, ex = nxt
                # Lemma 3.2: O, S, E collinear (tolerance relative to the geometry's size).
                if abs(sx * ex.y - sy * ex.x) > 1e-7 * r * r:
                    continue
                out.append((R * (phi1 + phi2), R * phi1, State(sx, sy, _wrap(h)),
                            State(ex.x, ex.y, _wrap(ex.theta))))
    return out


def optimal_dwell(x: float, y: float, theta: float, r: float, R: float) -> DwellResult:
    """The time-optimal (longest) path inside the convoy circle from an entry state (problem Pi_q0).

    x, y: entry point on the convoy circle (m); theta: entry heading (rad, CCW from east);
    r: convoy circle radius (m); R: minimum turn radius (m), r < R. Raises ValueError naming the
    failed condition when the entry is not on the circle or not in the feasible entry set (eq. 5).
    """
    check_entry(x, y, theta, r, R)
    entry = State(x, y, theta)
    best: DwellResult | None = None
    for name, turn in (("L", 1), ("R", -1)):
        res = _first_exit(x, y, theta, turn, r, R, on_circle=True)
        if res is None:  # pragma: no cover - impossible for a feasible entry
            continue
        phi, ex = res
        cand = DwellResult(name, R * phi, None, None, State(ex.x, ex.y, _wrap(ex.theta)), entry)
        if best is None or cand.dwell > best.dwell:
            best = cand
    for name, turn1 in (("LR", 1), ("RL", -1)):
        for dwell, ts, sp, ex in _switch_candidates(x, y, theta, turn1, r, R):
            if dwell > best.dwell:
                best = DwellResult(name, dwell, ts, sp, ex, entry)
    return best


def global_optimum_dwell(r: float, R: float) -> float:
    """Longest possible dwell over all entry states: 2R*asin(r/R) (Theorem 3.4)."""
    if not (0 < r < R):
        raise ValueError(f"need 0 < r < R, got r={r!r}, R={R!r}")
    return 2.0 * R * math.asin(r / R)


def optimal_entry_states(r: float, R: float, angle: float) -> tuple[State, State]:
    """The two optimal entry states of eq. 23 at rotation `angle` (rad).

    q = [-r cos(angle), -r sin(angle), +-asin(r/R) - angle]. (Eq. 23 as printed writes the
    heading as +-asin(r/R) - angle; rotating the two base states [-r, 0, +-asin(r/R)] of
    Theorem 3.4 by `angle` gives +-asin(r/R) + angle, which is what is returned: a rotation moves
    the heading with the point.)
    """
    if not (0 < r < R):
        raise ValueError(f"need 0 < r < R, got r={r!r}, R={R!r}")
    b = math.asin(r / R)
    px, py = -r * math.cos(angle), -r * math.sin(angle)
    return State(px, py, _wrap(angle + b)), State(px, py, _wrap(angle - b))


def is_optimal_entry(x: float, y: float, theta: float, r: float, R: float, tol: float = 1e-9) -> bool:
    """True when the state belongs to the optimal entry set Q* (eq. 23)."""
    if abs(math.hypot(x, y) - r) > ON_CIRCLE_TOL * r:
        return False
    ang = math.atan2(-y, -x)
    return any(abs(_wrap_pi(theta - s.theta)) <= tol for s in optimal_entry_states(r, R, ang))
