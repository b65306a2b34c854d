"""`convoy-mav upload DIR --connect URL ...`: verified, parallel, restorable mission upload."""

from __future__ import annotations

import argparse
import sys

from convoy_mav.cli.link_args import add_link_arguments

NAME = "upload"
HELP = "upload each aircraft's mission from a plan directory over MAVLink, verified"
ORDER = 50
DESCRIPTION = (
    "Upload each aircraft's mission from a `plan --out` directory to its autopilot, all vehicles in "
    "parallel, then download and compare every mission item by item. Before writing, each vehicle's "
    "current mission is saved as DIR/backups/<name>-sysid<N>-<UTC>.waypoints; a vehicle whose upload "
    "cannot be completed gets its backup back. Exit 0 only if every vehicle is verified.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("plan_dir", metavar="DIR", help="directory written by `convoy-mav plan --out`")
    add_link_arguments(p)
    p.add_argument("--backend", choices=("pymavlink", "mavsdk"), default="pymavlink")
    p.add_argument("--max-home-distance", type=float, default=500.0, metavar="M",
                   help="refuse a vehicle whose home is farther than this from the plan's launch "
                        "(metres; 0 skips the check; default 500)")
    p.add_argument("--attempts", type=int, default=3, help="upload attempts per vehicle (default 3)")
    p.add_argument("--timeout", type=float, default=5.0, metavar="S",
                   help="seconds to wait for each vehicle's HEARTBEAT (default 5)")
    p.add_argument("--only", metavar="NAME[,NAME...]",
                   help="upload and verify only these aircraft (e.g. after one was swapped or reset); "
                        "the others are not contacted, need not be on line, and keep their missions")
    p.add_argument("--no-param-check", action="store_true",
                   help="upload even if an ArduPlane's NAVL1_LIM_BANK / NAVL1_PERIOD / field elevation is not what "
                   "the plan assumed (its circle will then not be the planned one)")
    p.add_argument("--home-timeout", type=float, default=60.0, metavar="S",
                   help="seconds to wait for a vehicle that has no home position yet (just powered "
                        "on, no GPS fix), and for a NO_SPACE it answers right after boot (default 60)")
    p.add_argument("--in-flight", action="store_true",
                   help="write to vehicles that are armed (refused otherwise): every item goes with "
                        "its current flag cleared, so the autopilot keeps flying its current item number")
    p.add_argument("--dry-run", action="store_true",
                   help="show what would be sent to whom and run the checks; write nothing to any "
                        "vehicle (only heartbeats and read-only requests such as HOME_POSITION are sent)")


def run(args: argparse.Namespace) -> int:
    from convoy_mav.errors import LinkError
    from convoy_mav.link.signing import parse_signing_key
    from convoy_mav.link.upload import parse_map, upload_fleet

    if not args.connect and not args.dry_run:
        raise LinkError("--connect: missing; expected at least one connection string (or --dry-run)")
    if args.attempts < 1:
        raise LinkError(f"--attempts {args.attempts}: expected 1 or more")
    if args.max_home_distance < 0:
        raise LinkError(f"--max-home-distance {args.max_home_distance:g}: expected >= 0 m")
    if args.home_timeout < 0:
        raise LinkError(f"--home-timeout {args.home_timeout:g}: expected >= 0 s")
    only = None
    if args.only is not None:
        from convoy_mav.link.upload import load_plan_missions, parse_only
        only = parse_only(args.only, load_plan_missions(args.plan_dir))
    key = parse_signing_key(args.signing_key) if args.signing_key is not None else None
    if key is not None and args.backend == "mavsdk":
        raise LinkError("--signing-key needs --backend pymavlink: MAVSDK has no MAVLink 2 signing support")
    report = upload_fleet(args.plan_dir, args.connect, backend=args.backend, sysid_map=parse_map(args.map),
                          signing_key=key, home_max_distance_m=args.max_home_distance,
                          dry_run=args.dry_run, attempts=args.attempts, discover_timeout_s=args.timeout,
                          only=only, home_timeout_s=args.home_timeout,
                          check_params=not args.no_param_check, in_flight=args.in_flight)
    print(report.table())
    if only is not None:
        n_all = len(report.outcomes)
        print(f"--only: {', '.join(only)} ({len(only)} of {n_all} aircraft); the others were not contacted")
    if report.dry_run:
        print("dry run: nothing was written to any vehicle")
        return 0
    failed = [o for o in report.outcomes if o.status not in ("verified", "skipped")]
    if failed:
        for o in failed:
            print(f"convoy-mav upload: error: {o.name} (sysid {o.sysid}) failed: {o.reason}; "
                  f"it now holds {o.holds}", file=sys.stderr)
        return 1
    return 0
