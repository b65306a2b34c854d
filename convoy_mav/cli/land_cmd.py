"""`convoy-mav land DIR --connect URL ...`: end the watch, bring every aircraft home."""

from __future__ import annotations

import argparse

from convoy_mav.cli.link_args import add_link_arguments

NAME = "land"
HELP = "end the watch: land the aircraft one at a time at their launch point"
ORDER = 57
DESCRIPTION = (
    "Send the aircraft of a `plan --out` directory home one at a time, at the crew's interval: each "
    "leaves its circle at its leave point and flies the landing its mission carries (ArduPlane: "
    "MAV_CMD_DO_LAND_START to its DO_LAND_START sequence; PX4: its way-home items made current), at "
    "its own layer, then down the glide slope to its launch point. Reports each aircraft landed and "
    "disarmed (one line each, with its distance from its launch point) and exits 1 naming any that "
    "did not land in time.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("plan_dir", metavar="DIR", help="directory written by `convoy-mav plan --out` and uploaded")
    add_link_arguments(p)
    p.add_argument("--interval", type=float, metavar="S",
                   help="vehicle seconds between two aircraft leaving (default: the plan's crew interval, "
                        "plan.json crew.interval_s, else 60)")
    p.add_argument("--only", action="append", default=[], metavar="NAME",
                   help="land only this aircraft (repeatable; the others keep flying)")
    p.add_argument("--timeout", type=float, metavar="S",
                   help="per aircraft, vehicle seconds from being sent home to standing disarmed "
                        "(default: from its route length and airspeed)")
    p.add_argument("--time-scale", type=float, metavar="X",
                   help="vehicle seconds per wall second (default: measured from the vehicles' clocks)")
    p.add_argument("--dry-run", action="store_true", help="say what would be sent to whom and when; send nothing")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from convoy_mav.control.land import land_fleet
    from convoy_mav.errors import LinkError
    from convoy_mav.link.signing import parse_signing_key
    from convoy_mav.link.upload import parse_map

    if not Path(args.plan_dir).is_dir():
        raise LinkError(f"{args.plan_dir}: not a directory; expected the output of `convoy-mav plan --out`")
    for opt, v in (("--interval", args.interval), ("--timeout", args.timeout), ("--time-scale", args.time_scale)):
        if v is not None and not (v >= 0 if opt == "--interval" else v > 0):
            raise LinkError(f"{opt} {v:g}: expected {'>= 0' if opt == '--interval' else '> 0'}")
    if not args.connect and not args.dry_run:
        raise LinkError("--connect: missing; expected at least one connection string")
    key = parse_signing_key(args.signing_key) if args.signing_key is not None else None
    report = land_fleet(args.plan_dir, args.connect, sysid_map=parse_map(args.map), signing_key=key,
                        interval_s=args.interval, only=args.only or None, dry_run=args.dry_run,
                        timeout_s=args.timeout, time_scale=args.time_scale)
    if report.dry_run:
        return 0
    failed = report.failed
    if failed:
        names = ", ".join(f"{s.name} (sysid {s.sysid})" for s in failed)
        print(f"convoy-mav land: error: not landed: {names}")
        return 1
    return 0
