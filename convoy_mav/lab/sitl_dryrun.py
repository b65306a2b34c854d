"""`python -m convoy_mav.lab.sitl_dryrun SCENARIO [--start common] ...`: the dry run on ArduPlane SITL.

Starts one ArduPlane SITL instance per aircraft of the scenario (home at the scenario's launch
point, lined up on its launch heading, wind from the scenario's [wind] set as SIM_WIND_SPD /
SIM_WIND_DIR), inside a private network namespace, then runs exactly what a user runs against
vehicles of their own: `convoy-mav dryrun SCENARIO --connect tcp:127.0.0.1:5760 --connect ...`.
Needs ARDUPLANE (see lab.arduplane).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from convoy_mav.lab.arduplane import ArduPlaneFleet
from convoy_mav.lab.netns import enter_private_netns


def sitl_params_for(plan, extra: dict[str, float] | None = None) -> dict[str, float]:
    """SITL parameters that make the simulated world the scenario's: its wind."""
    p: dict[str, float] = {}
    w = plan.scenario.wind
    if w is not None and w.speed_mps > 0:
        p["SIM_WIND_SPD"] = float(w.speed_mps)
        p["SIM_WIND_DIR"] = float(w.from_deg)
    return p | dict(extra or {})


def fleet_for(plan, *, speedup: float = 10.0, timing: str = "mission", params: dict[str, float] | None = None,
              keep_dir: str | Path | None = None) -> ArduPlaneFleet:
    """An ArduPlane SITL fleet set up as the plan expects (sysids, home, wind), each aircraft
    lined up on the take-off heading its mission's timeline assumes, as a ground crew would."""
    from convoy_mav.missions.build import build_missions

    flights = build_missions(plan, timing=timing)[0].flights
    heads = [float(f.takeoff_heading_deg) for f in flights]
    return ArduPlaneFleet(plan.n_aircraft, sysid_base=plan.aircraft[0].sysid,
                          home=(plan.launch_lat_deg, plan.launch_lon_deg, plan.launch_alt_amsl_m, heads[0]),
                          headings_deg=heads, speedup=speedup,
                          params=sitl_params_for(plan, params), keep_dir=keep_dir)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m convoy_mav.lab.sitl_dryrun", description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario")
    ap.add_argument("--speedup", type=float, default=10.0, help="SITL speed-up (default 10)")
    ap.add_argument("--keep-dir", help="keep the SITL working directories (logs) here")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="extra SITL parameter at boot; repeatable")
    args, rest = ap.parse_known_args(argv)
    from convoy_mav.cli import main as cli_main
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import load_scenario

    extra = {}
    for p in args.param:
        k, _, v = p.partition("=")
        extra[k] = float(v)
    plan = make_plan(load_scenario(args.scenario))
    enter_private_netns()
    with fleet_for(plan, speedup=args.speedup, params=extra, keep_dir=args.keep_dir) as fleet:
        conns = [x for ep in fleet.endpoints for x in ("--connect", ep)]
        return cli_main(["dryrun", args.scenario, *conns, *rest])


if __name__ == "__main__":
    sys.exit(main())
