"""Planner benchmark: `python -m convoy_mav.planner.bench` prints timings against targets.

Targets (2-core CI machine): optimal_dwell under 100 us per call (it is closed form), a
wind-aware protection_circles for 6 aircraft under 50 ms, make_plan for each bundled scenario
under 50 ms (it runs on every `convoy-mav plan`; timed cold: the planner's shared node grids are
cleared before every run, as in a fresh `convoy-mav plan` process).
"""

from __future__ import annotations

import math
import random
import sys
import time
from pathlib import Path

from convoy_mav.planner import optimal_dwell, protection_circles, wind_vector_mps

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def _best_of(fn, repeat: int = 3) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> int:
    ok = True
    rng = random.Random(7)
    cases = []
    for _ in range(2000):
        R = rng.uniform(10, 500)
        r = R * rng.uniform(0.1, 0.95)
        psi = rng.uniform(-math.pi, math.pi)
        rel = rng.uniform(-1.5, 1.5)
        cases.append((r * math.cos(psi), r * math.sin(psi), psi + math.pi + rel, r, R))
    t = _best_of(lambda: [optimal_dwell(*c) for c in cases]) / len(cases)
    ok &= t < 100e-6
    print(f"optimal_dwell            {t * 1e6:8.1f} us/call   (target < 100 us)")

    we, wn = wind_vector_mps(7.0, 260.0)
    t = _best_of(lambda: protection_circles(84.0, 170.0, 6, airspeed_mps=22.0, gamma_rad=1.0,
                                            wind_e_mps=we, wind_n_mps=wn))
    ok &= t < 0.05
    print(f"protection_circles (wind) {t * 1e3:7.1f} ms        (target < 50 ms)")

    from convoy_mav.plan import make_plan
    from convoy_mav.planner.wind import clear_caches
    from convoy_mav.scenario import load_scenario

    def cold(sc):
        clear_caches()
        make_plan(sc)

    for path in sorted(MISSIONS.glob("*.toml")):
        sc = load_scenario(path)
        t = _best_of(lambda: cold(sc), repeat=5)
        ok &= t < 0.05
        print(f"make_plan {path.name:<16} {t * 1e3:7.1f} ms        (target < 50 ms, cold)")
    print("all targets met" if ok else "TARGET MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
