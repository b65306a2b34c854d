"""Every benchmark, one command: `python -m convoy_mav.bench` (each with its default settings).

Speed targets are checked here, with printed figures, never in timed unit tests:
planner (closed form and plan building), fake-vehicle flight model, whole fake vehicles with
telemetry, fleet upload over MAVLink (pymavlink, MAVSDK, MAVProxy, protocol floor), and the
whole `convoy-mav upload` command as a user runs it (1 and 20 vehicles, parameter check on).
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
    ("upload command", "convoy_mav.link.bench", ["--command-only"]),
)


def main() -> int:
    rc = 0
    for title, module, *argv in BENCHES:
        print(f"\n=== {title} ({module}) ===", flush=True)
        t0 = time.perf_counter()
        mod = importlib.import_module(module)
        # each bench with the arguments listed (none: its defaults), never ours
        code = mod.main(argv[0] if argv else []) if mod.main.__code__.co_argcount else mod.main()
        print(f"({title}: {time.perf_counter() - t0:.1f} s wall)", flush=True)
        rc = rc or int(code or 0)
    return rc


if __name__ == "__main__":
    sys.exit(main())
