"""`convoy-mav start DIR --connect URL ...`: start the fleet on schedule and watch its phase."""

from __future__ import annotations

import argparse

from convoy_mav.cli.link_args import add_link_arguments

NAME = "start"
HELP = "start each aircraft at its scheduled offset and monitor phase and handoff spacing"
ORDER = 55
DESCRIPTION = (
    "Put each aircraft of a `plan --out` directory in AUTO and start it (ArduPlane: AUTO then arm; "
    "PX4: arm then MISSION_START) at its scheduled offset, or release it from its staging hold "
    "(plans written with release timing), all in the vehicles' own time; then show each "
    "aircraft's timing error on its circle and the handoff spacing. --keep-phase corrects drift "
    "with small DO_CHANGE_SPEED airspeed changes within the aircraft's limits. Ctrl-C stops "
    "monitoring and leaves the aircraft flying their missions.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("plan_dir", metavar="DIR", help="directory written by `convoy-mav plan --out` and uploaded")
    add_link_arguments(p)
    p.add_argument("--keep-phase", action="store_true",
                   help="correct timing drift with small airspeed changes (DO_CHANGE_SPEED)")
    p.add_argument("--phase-reference", choices=("fleet", "plan"), default="fleet",
                   help="keep spacing relative to the fleet (default) or to the plan's absolute clock")
    p.add_argument("--duration", type=float, metavar="S",
                   help="stop monitoring after S vehicle seconds (default: until Ctrl-C)")
    p.add_argument("--time-scale", type=float, metavar="X",
                   help="vehicle seconds per wall second (default: measured from the vehicles' clocks)")
    p.add_argument("--delay", action="append", default=[], metavar="NAME=S",
                   help="start NAME S vehicle seconds late (rehearsal of a late starter); repeatable")
    p.add_argument("--crew", action="store_true",
                   help="the ground crew arms and launches each aircraft (one at a time, as the plan's crew "
                   "brief says, in any order and at any moment); start arms nothing, takes T0 from the first "
                   "take-off, takes an aircraft already flying its mission as it is, and releases each hold by "
                   "position")
    p.add_argument("--release", choices=("position", "clock"), default=None,
                   help="release timing: let each aircraft leave its hold as it passes its exit point on "
                   "the lap that makes its slot, its hold airspeed phasing it onto that beat (default), or "
                   "at its release time wherever it is on the hold (clock; the default for a plan without a crew brief)")
    p.add_argument("--battery-reserve", type=float, default=25.0, metavar="PCT",
                   help="report an aircraft on its slot whose SYS_STATUS battery is below this as lost "
                        "(percent; default 25; 0: never)")
    p.add_argument("--lost-after", type=float, default=None, metavar="S",
                   help="report an aircraft on its slot silent this long (vehicle seconds) as lost "
                        "(default: a quarter lap, at least 5 s)")
    p.add_argument("--no-correct", action="store_true",
                   help="measure each flown circle but never rewrite a loiter item in flight (default: "
                        "correct a circle off the plan by more than 3 m in radius or 5 m in centre)")


def _delays(items: list[str]) -> dict[str, float]:
    from convoy_mav.errors import LinkError

    out = {}
    for it in items:
        name, eq, val = it.partition("=")
        try:
            out[name.strip()] = float(val)
        except ValueError:
            raise LinkError(f"--delay {it!r}: expected NAME=SECONDS") from None
        if not eq or not name.strip():
            raise LinkError(f"--delay {it!r}: expected NAME=SECONDS")
    return out


def run(args: argparse.Namespace) -> int:
    from convoy_mav.errors import LinkError
    from convoy_mav.link.signing import parse_signing_key
    from convoy_mav.control.fleet import start_fleet
    from convoy_mav.link.upload import parse_map

    if not args.connect:
        raise LinkError("--connect: missing; expected at least one connection string")
    if args.duration is not None and args.duration <= 0:
        raise LinkError(f"--duration {args.duration:g}: expected > 0 s")
    if args.time_scale is not None and args.time_scale <= 0:
        raise LinkError(f"--time-scale {args.time_scale:g}: expected > 0")
    if not 0 <= args.battery_reserve <= 100:
        raise LinkError(f"--battery-reserve {args.battery_reserve:g}: expected 0-100 (percent)")
    if args.lost_after is not None and args.lost_after <= 0:
        raise LinkError(f"--lost-after {args.lost_after:g}: expected > 0 s")
    key = parse_signing_key(args.signing_key) if args.signing_key is not None else None
    report = start_fleet(args.plan_dir, args.connect, sysid_map=parse_map(args.map), signing_key=key,
                         duration_s=args.duration, keep_phase=args.keep_phase, time_scale=args.time_scale,
                         phase_reference=args.phase_reference, delays_s=_delays(args.delay),
                         correct_circle=not args.no_correct, release_by=args.release,
                         start_mode="crew" if args.crew else "scheduled",
                         battery_reserve_pct=args.battery_reserve, lost_after_s=args.lost_after)
    for st in report.statuses:
        if st.release_t_s is not None:
            print(f"{st.name}: released at T0+{st.release_t_s:.1f} s by position, {st.release_phase_s:+.2f} s "
                  f"off its slot's beat" + (f", {st.release_laps_late} lap(s) after its planned release"
                                            if st.release_laps_late else ""))
    for a, b, planned, measured in report.entry_spacing():
        print(f"entry spacing {a} -> {b}: planned {planned:.1f} s, measured {measured:.1f} s")
    failed = [s for s in report.statuses if s.error]
    for s in failed:
        print(f"convoy-mav start: error: {s.name} (sysid {s.sysid}): {s.error}")
    return 1 if failed else 0
