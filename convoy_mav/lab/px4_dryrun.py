"""`python -m convoy_mav.lab.px4_dryrun SCENARIO [dryrun options]`: the dry run on PX4's own SITL.

Starts one PX4 SIH fixed-wing instance per aircraft of the scenario (sysids 1..N, home where the
plan's crew brief launches it: the launch point, PX4_HOME_ALT 0, see lab.px4; SIH starts every
airframe facing north, and PX4 takes off toward the NAV_TAKEOFF position on the runway heading), inside a private network namespace,
turns down the 50 Hz streams nobody reads, then runs what a user runs against vehicles of their
own: `convoy-mav dryrun SCENARIO --connect udpin:127.0.0.1:14550` (one link, the whole fleet).
Needs PX4_SITL_DIR. PX4 SIH runs at real time: a dry run takes real minutes.
"""

from __future__ import annotations

import argparse
import sys

from convoy_mav.lab.netns import enter_private_netns
from convoy_mav.lab.px4 import GCS_URL, Px4Error, Px4Fleet, build_dir_from_env


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m convoy_mav.lab.px4_dryrun", description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario")
    ap.add_argument("--keep-dir", help="keep the PX4 working directories (logs) here")
    args, rest = ap.parse_known_args(argv)
    from convoy_mav.cli import main as cli_main
    from convoy_mav.link.connection import Link
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import load_scenario

    build = build_dir_from_env()
    if build is None:
        print("px4_dryrun: PX4_SITL_DIR is not set; expected the built px4_sitl_default tree", file=sys.stderr)
        return 2
    from convoy_mav.errors import ConvoyMavError
    from convoy_mav.lab.sitl_dryrun import crew_stand

    try:
        plan = make_plan(load_scenario(args.scenario))
        stand = crew_stand(plan)
    except (ConvoyMavError, OSError) as exc:
        print(f"px4_dryrun: {exc}", file=sys.stderr)
        return 2
    if [a.sysid for a in plan.aircraft] != list(range(1, plan.n_aircraft + 1)):
        print("px4_dryrun: aircraft.sysids must be 1..N (PX4 instance N is sysid N+1)", file=sys.stderr)
        return 2
    print(f"px4_dryrun: {plan.n_aircraft} PX4 SIH at {stand[0]:.7f}, {stand[1]:.7f} (the crew brief's launch point), "
          f"runway {stand[3]:.0f} deg ({getattr(plan, 'launch_heading_from', 'the crew brief')})", flush=True)
    enter_private_netns()
    from pathlib import Path
    try:
        with Px4Fleet(build, plan.n_aircraft, Path(args.keep_dir) if args.keep_dir else None,
                      home=(stand[0], stand[1]), keep=bool(args.keep_dir)) as fleet:
            with Link(GCS_URL) as link:
                fleet.quiet_streams(link)
            return cli_main(["dryrun", args.scenario, "--connect", GCS_URL, *rest])
    except Px4Error as exc:
        print(f"px4_dryrun: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
