"""Independent brute force for the single-UAV dwell problem (test oracle, not product code).

It shares nothing with convoy_mav.planner: it steps the Dubins kinematics (eq. 1) forward with
a piecewise-constant turn rate of +-1/R for every L/R sequence with up to two switches, the
switch times on a grid, and measures when each path first leaves the convoy disk.
"""

from __future__ import annotations

import math

import numpy as np


def simulate(x0, y0, th0, r, R, first_turn, s1, s2, h):
    """Dwell (m) of many bang-bang paths at once.

    Turn is `first_turn` (+1 left, -1 right) before step s1, the opposite until step s2, then
    `first_turn` again. s1, s2: integer arrays of switch steps (s1 <= s2); h: step length (m).
    Each step is an exact arc, so positions at step boundaries are exact; the exit is found by
    linear interpolation of |p|^2 - r^2 inside the step where it changes sign.
    """
    s1 = np.asarray(s1)
    s2 = np.asarray(s2)
    P = s1.size
    K = int(math.ceil(math.pi * R / h)) + 4        # no path stays inside longer than pi*R
    x = np.full(P, float(x0))
    y = np.full(P, float(y0))
    th = np.full(P, float(th0))
    sin_th, cos_th = np.sin(th), np.cos(th)
    dwell = np.full(P, np.nan)
    idx = np.arange(P)        # the paths still inside; those that left are dropped (same result, cheaper)
    r2 = r * r
    dphi = h / R
    f_prev = x * x + y * y - r2
    for k in range(K):
        turn = np.where(k < s1, first_turn, np.where(k < s2, -first_turn, first_turn))
        th_new = th + turn * dphi
        sin_new, cos_new = np.sin(th_new), np.cos(th_new)
        # exact arc of length h with curvature turn/R
        x_new = x + turn * R * (sin_new - sin_th)
        y_new = y - turn * R * (cos_new - cos_th)
        f_new = x_new * x_new + y_new * y_new - r2
        out = f_new > 0
        if out.any():
            frac = np.clip(-f_prev[out] / (f_new[out] - f_prev[out]), 0.0, 1.0)
            dwell[idx[out]] = (k + frac) * h
            keep = ~out
            if not keep.any():
                break
            idx, s1, s2 = idx[keep], s1[keep], s2[keep]
            th_new, sin_new, cos_new = th_new[keep], sin_new[keep], cos_new[keep]
            x_new, y_new, f_new = x_new[keep], y_new[keep], f_new[keep]
        x, y, th, sin_th, cos_th, f_prev = x_new, y_new, th_new, sin_new, cos_new, f_new
    return dwell


def brute_force_dwell(x0, y0, th0, r, R, *, step_frac=0.004, stride1=1, stride2=6):
    """Best dwell over L, R, LR, RL, LRL, RLR with switch times on the simulation grid.

    Returns (best dwell m, description). step_frac: step length / R.
    """
    h = step_frac * R
    K = int(math.ceil(math.pi * R / h)) + 4
    best = (-1.0, "")
    for first in (1, -1):
        # no switch (s1 = K) and one switch (s2 = K)
        s1 = np.arange(0, K + 1, stride1)
        d1 = simulate(x0, y0, th0, r, R, first, s1, np.full_like(s1, K + 1), h)
        i = int(np.nanargmax(d1))
        a_name, b_name = ("L", "R") if first > 0 else ("R", "L")
        name = b_name if s1[i] == 0 else a_name + ("" if s1[i] >= K else b_name)
        if d1[i] > best[0]:
            best = (float(d1[i]), f"{name} s1={s1[i] * h:.4f}")
        # two switches on a coarser grid for the second switch
        a, b = np.meshgrid(np.arange(0, K, 2 * stride1), np.arange(0, K, stride2), indexing="ij")
        mask = b > a
        a, b = a[mask], b[mask]
        d2 = simulate(x0, y0, th0, r, R, first, a, b, h)
        j = int(np.nanargmax(d2))
        if d2[j] > best[0]:
            best = (float(d2[j]), f"{'LRL' if first > 0 else 'RLR'} s1={a[j] * h:.4f} s2={b[j] * h:.4f}")
    return best


def dwell_of_sequence(x0, y0, th0, r, R, sequence, switch_time, step_frac=0.0005):
    """Simulated dwell of one given sequence ('L', 'R', 'LR', 'RL') and switch time (m)."""
    h = step_frac * R
    first = 1 if sequence[0] == "L" else -1
    K = int(math.ceil(math.pi * R / h)) + 4
    if len(sequence) == 1:
        s1 = K + 1
    else:
        s1 = switch_time / h
    # a fractional switch: simulate with the switch at the nearest step
    s1 = int(round(s1))
    return float(simulate(x0, y0, th0, r, R, first, np.array([s1]), np.array([K + 1]), h)[0])
