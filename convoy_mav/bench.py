"""Every benchmark, one command: `python -m convoy_mav.bench` (each with its default settings).

Speed targets are checked here, with printed figures, never in timed unit tests:
planner (closed form and plan building), fake-vehicle flight model, whole fake vehicles with
telemetry, and fleet upload over MAVLink (pymavlink, MAVSDK, MAVProxy, protocol floor).
"""

from __future__ import annotations

import importlib
import sys
import time

BENCHES = (
    ("planner", "convoy_mav.planner.bench"),
    ("sim flight model", "convoy_mav.sim.bench_air"),
    ("sim vehicles on the wire", "convoy_mav.sim.bench"),
    ("fleet upload", "convoy_mav.link.bench"),
)


def main() -> int:
    rc = 0
    for title, module in BENCHES:
        print(f"\n=== {title} ({module}) ===", flush=True)
        t0 = time.perf_counter()
        mod = importlib.import_module(module)
        # each bench's own defaults; those taking argv get an empty list, not ours
        code = mod.main([]) if mod.main.__code__.co_argcount else mod.main()
        print(f"({title}: {time.perf_counter() - t0:.1f} s wall)", flush=True)
        rc = rc or int(code or 0)
    return rc


if __name__ == "__main__":
    sys.exit(main())
