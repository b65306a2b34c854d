"""Benchmark of the flight model alone: simulated seconds per wall-clock second.

    python -m convoy_mav.sim.bench_air [--sim-s 600] [--step-s 0.1]

Each aircraft takes off and flies a waypoint leg into a loiter in 6 m/s wind with 1 m/s gusts,
stepped in ``--step-s`` increments (50 Hz physics, 10 Hz guidance inside), reading the telemetry
properties every step as the wire side does at 10 Hz. Prints the speed-up for 1, 5 and 20
aircraft on one core, and the wall time of one simulated second of one aircraft.
"""

from __future__ import annotations

import argparse
import time

from convoy_mav import geo
from convoy_mav.sim.aircraft import Aircraft, SimItem

HOME = (-35.3632621, 149.1652374, 584.09)


def _aircraft(i: int, personality: str) -> Aircraft:
    a = Aircraft(personality=personality, home_lat_deg=HOME[0], home_lon_deg=HOME[1],
                 home_alt_amsl_m=HOME[2], wind_speed_mps=6.0, wind_from_deg=270.0,
                 gust_mps=1.0, seed=i)

    def e7(e: float, n: float) -> tuple[int, int]:
        lat, lon, _ = geo.enu2geodetic(e, n, 0.0, *HOME)
        return round(lat * 1e7), round(lon * 1e7)

    items = [SimItem(0, 0, 16, 0, 0, 0, 0, *e7(0, 0), HOME[2])] if personality == "ardupilot" \
        else []
    for frame, cmd, p3, pos, alt in ((6, 22, 0.0, (0, 0), 60.0), (6, 16, 0.0, (800, 400), 100.0),
                                     (6, 17, -150.0 - 10 * i, (0, 900 + 50 * i), 100.0)):
        x, y = e7(*pos) if cmd != 22 else (0, 0)
        items.append(SimItem(len(items), frame, cmd, 0, 0, p3, 0, x, y, alt))
    a.set_mission(items)
    a.arm(True)
    a.start_mission()
    return a


def run(n: int, sim_s: float, step_s: float, personality: str = "ardupilot") -> float:
    fleet = [_aircraft(i, personality) for i in range(n)]
    steps = int(sim_s / step_s)
    t0 = time.perf_counter()
    sink = 0.0
    for _ in range(steps):
        for a in fleet:
            a.step(step_s)
            # what a GLOBAL_POSITION_INT + ATTITUDE + VFR_HUD at 10 Hz reads
            sink += (a.lat_deg + a.lon_deg + a.alt_amsl_m + a.relative_alt_m + a.vel_north_mps
                     + a.vel_east_mps + a.climb_mps + a.heading_deg + a.roll_deg + a.pitch_deg
                     + a.yaw_deg + a.airspeed_mps + a.groundspeed_mps + a.throttle_pct)
    wall = time.perf_counter() - t0
    return steps * step_s / wall


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m convoy_mav.sim.bench_air", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sim-s", type=float, default=600.0, help="simulated seconds per run")
    ap.add_argument("--step-s", type=float, default=0.1, help="Aircraft.step size, seconds")
    args = ap.parse_args(argv)
    print(f"flight model only, {args.sim_s:.0f} simulated s, step {args.step_s} s, "
          f"50 Hz physics, telemetry properties read every step")
    for personality in ("ardupilot", "px4"):
        for n in (1, 5, 20):
            x = run(n, args.sim_s, args.step_s, personality)
            print(f"  {personality:9s} {n:2d} aircraft: {x:9.0f} x real time, "
                  f"{1000.0 / (x * n):.3f} ms wall per aircraft per simulated second")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
