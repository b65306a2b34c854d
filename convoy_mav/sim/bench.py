"""Benchmark: simulated seconds per wall-clock second for fleets of fake vehicles.

    python -m convoy_mav.sim.bench [--seconds 4] [--counts 1,5,20] [--autopilot ardupilot]

Each fleet runs as fast as it can (speed-up = inf) on ONE core (the process pins itself to
one CPU), with every vehicle airborne, armed and flying a NAV_LOITER_UNLIM mission in AUTO, and
with full telemetry streaming over loopback UDP to a client that drains it (the client runs in
the same process, so its cost is counted too). The figure printed is the speed-up the fleet
sustains: simulated flight seconds per wall second, shared by all its vehicles.
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import sys
import threading
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from convoy_mav.sim.fleet import Fleet
from convoy_mav.sim.protocol import WireItem


def _loiter_mission(autopilot: str, lat: float, lon: float) -> list[WireItem]:
    loiter = WireItem(seq=0, frame=6, command=17, param3=150.0, x=int(round(lat * 1e7)),
                      y=int(round(lon * 1e7)), z=100.0)
    if autopilot == "ardupilot":
        home = WireItem(seq=0, frame=0, command=16, x=loiter.x, y=loiter.y, z=0.0)
        return [home, loiter]
    return [loiter]


def run_one(count: int, seconds: float, autopilot: str) -> dict:
    with Fleet(count=count, autopilot=autopilot, speedup=math.inf, airborne=True) as fleet:
        client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        client.bind(("127.0.0.1", 0))
        client.settimeout(0.05)
        mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav)
        for port in fleet.ports:
            client.sendto(hb, ("127.0.0.1", port))
        for fv in fleet.vehicles:
            a = fv.aircraft
            fv.load_mission(_loiter_mission(autopilot, a.lat_deg, a.lon_deg))
            fv.call(lambda v: v.aircraft.start_mission())
        received = [0, 0]
        stop = threading.Event()

        def drain():
            while not stop.is_set():
                try:
                    data = client.recv(65536)
                except socket.timeout:
                    continue
                received[0] += 1
                received[1] += len(data)

        t = threading.Thread(target=drain, daemon=True)
        t.start()
        sim0, w0 = fleet.sim_time_s, time.monotonic()
        time.sleep(seconds)
        sim1, w1 = fleet.sim_time_s, time.monotonic()
        stop.set()
        t.join()
        client.close()
        if fleet.error:
            raise fleet.error
        return {"vehicles": count, "speedup": (sim1 - sim0) / (w1 - w0),
                "datagrams_per_s": received[0] / (w1 - w0), "bytes_per_s": received[1] / (w1 - w0)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m convoy_mav.sim.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=4.0, help="wall seconds per fleet size")
    ap.add_argument("--counts", default="1,5,20", help="fleet sizes, comma separated")
    ap.add_argument("--autopilot", choices=("ardupilot", "px4"), default="ardupilot")
    args = ap.parse_args(argv)
    try:
        counts = [int(c) for c in args.counts.split(",")]
    except ValueError:
        print(f"bench: error: --counts {args.counts!r}; expected integers like 1,5,20", file=sys.stderr)
        return 2
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    print(f"fake-vehicle fleet, {args.autopilot}, telemetry on, one core, {args.seconds:g} s each")
    print(f"{'vehicles':>8} {'sim s / wall s':>15} {'telemetry dgram/s':>18} {'kB/s':>8}")
    for n in counts:
        r = run_one(n, args.seconds, args.autopilot)
        print(f"{r['vehicles']:>8} {r['speedup']:>15.1f} {r['datagrams_per_s']:>18.0f} {r['bytes_per_s'] / 1000:>8.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
