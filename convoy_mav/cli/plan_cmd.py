"""`convoy-mav plan SCENARIO.toml`: compute and print the protection plan."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from convoy_mav.plan import tas_factor

NAME = "plan"
HELP = "compute the loiter circles, fleet size and timing for a scenario"
ORDER = 10
DESCRIPTION = (
    "Read a scenario TOML file, size the fleet with the paper's eq. 24 (wind-aware: dwell time "
    "against lap time), place the loiter circles and print them: N, R, r, circle centres as "
    "lat/lon, each aircraft's phase and entry offset, the expected covered fraction, the handoff "
    "slack, the flown-radius error the plan tolerates, and warnings. Too few aircraft is a "
    "warning (on stderr) stating the coverage they give."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", metavar="SCENARIO.toml", help="scenario file (see missions/*.toml)")
    parser.add_argument("--json", action="store_true",
                        help="print the plan as one JSON object on stdout (warnings still go to stderr)")
    parser.add_argument("--timing", choices=("mission", "release"), default=None,
                        help="with --out: timing offsets held inside each mission (default without "
                        "[launch] interval_s), or staging holds the ground releases (default with it: "
                        "aircraft launched one at a time wait on their holds)")
    parser.add_argument("--connect", action="append", default=[], metavar="URL",
                        help="plan for the launch as it is: read where each vehicle stands (home), the "
                        "heading it faces and its loiter parameters (SITL or not) from the vehicles "
                        "(repeat per vehicle or link, e.g. tcp:127.0.0.1:5760)")
    parser.add_argument("--ready-timeout", type=float, default=120.0, metavar="SECONDS",
                        help="with --connect: how long to wait for the vehicles to be ready (default 120)")
    parser.add_argument("--out", metavar="DIR",
                        help="also write the plan's files (missions, plan.json, maps) into DIR")


def _fmt_s(v: float) -> str:
    return "unlimited (one circle covers)" if math.isinf(v) else f"{v:.2f} s"


def format_plan(plan) -> str:
    """The plan as readable text."""
    sc = plan.scenario
    lines = [f"convoy-mav plan: {sc.name}  ({sc.source})"]
    if sc.description:
        lines.append(f"  {sc.description}")
    lines += [
        f"convoy     {plan.convoy_lat_deg:.7f}, {plan.convoy_lon_deg:.7f}  ground {plan.convoy_alt_amsl_m:.1f} m AMSL"
        + (f"  ({plan.convoy_ground_note})" if plan.convoy_ground_note else ""),
        f"launch     {plan.launch_lat_deg:.7f}, {plan.launch_lon_deg:.7f}  {plan.launch_alt_amsl_m:.1f} m AMSL",
        f"sensor     r = {plan.sensor_radius_m:.1f} m" + (
            f"  (nadir FOV {sc.sensor.fov_deg:g} deg at {sc.aircraft.altitude_m:g} m)" if sc.sensor.fov_deg else ""),
        f"turn       R = {plan.turn_radius_m:.1f} m  (minimum {plan.min_turn_radius_m:.1f} m for groundspeed "
        f"{max(sc.aircraft.airspeed_mps, sc.aircraft.max_airspeed_mps or 0) * tas_factor(sc) + sc.wind.speed_mps:.1f} m/s"
        f" (true airspeed at {sc.convoy.ground_alt_m + sc.aircraft.altitude_m:.0f} m AMSL + wind)"
        + (f" at {sc.aircraft.max_bank_deg:g} deg bank" if sc.aircraft.max_bank_deg else "")
        + f" + {sc.aircraft.tracking_margin_m:g} m margin)",
        f"fleet      N = {plan.n_required} required, {plan.n_aircraft} planned  "
        f"({plan.scenario.aircraft.autopilot}, {plan.layout} layout, {plan.direction})",
        f"timing     lap {plan.lap_s:.2f} s, dwell {_fmt_s(plan.dwell_s)} per lap, "
        f"entries every {plan.lap_s / plan.n_aircraft:.2f} s",
        f"coverage   {100 * plan.covered_fraction:.1f}% expected"
        + (f", gap {plan.gap_s:.2f} s per handoff" if plan.gap_s > 0 else ", continuous"),
        f"slack      {_fmt_s(plan.handoff_slack_s)} of timing error tolerated per handoff"
        + (f" (asked {plan.handoff_margin_s:g} s)" if plan.handoff_margin_s else ""),
    ]
    if plan.radius_error_min_m is not None:
        lines.append(f"radius     still continuous if the flown radius is R {plan.radius_error_min_m:+.1f} "
                     f"to {plan.radius_error_max_m:+.1f} m (same centre)"
                     + (f"; keeping {plan.handoff_margin_s:g} s of slack: {plan.radius_error_margin_min_m:+.1f} "
                        f"to {plan.radius_error_margin_max_m:+.1f} m"
                        if plan.handoff_margin_s and plan.radius_error_margin_min_m is not None else ""))
    else:
        lines.append("radius     not continuous even at the commanded radius")
    if plan.loiter_note:
        lines.append(f"loiter     {plan.loiter_note}")
    if plan.n_aircraft > 1:
        lines.append(f"separation {plan.min_separation_m:.1f} m closest approach between aircraft "
                     f"(asked >= {sc.plan.min_separation_m:g} m)")
    w = plan.wind
    if w is not None:
        lines += [
            f"wind       {w.speed_mps:g} m/s from {w.from_deg:g} deg: chord flown into the wind "
            f"(centre bearing {w.chosen_center_bearing_deg:.1f} deg): dwell {w.chosen_dwell_s:.2f} s of "
            f"{w.lap_s:.2f} s, N = {w.chosen_n} from dwell vs lap time",
            f"           wind-blind: still air gives dwell {w.still_air_dwell_s:.2f} s of {w.still_air_lap_s:.2f} s, "
            f"N = {w.still_air_n}; chord downwind gives dwell {w.worst_dwell_s:.2f} s, N = {w.worst_n}; "
            f"{w.still_air_n} aircraft cover {100 * w.blind_worst_covered_fraction:.1f}% (downwind) to "
            f"{100 * w.blind_best_covered_fraction:.1f}% (upwind)",
        ]
    lines.append("")
    lines.append(f"{'name':<6} {'sysid':>5} {'centre lat':>12} {'centre lon':>12} {'R m':>7} {'dir':>4} "
                 f"{'alt m':>6} {'phase deg':>9} {'entry s':>8} {'entry lat':>12} {'entry lon':>12} {'hdg':>6}")
    for a in plan.aircraft:
        lines.append(f"{a.name:<6} {a.sysid:>5} {a.center_lat_deg:>12.7f} {a.center_lon_deg:>12.7f} "
                     f"{a.radius_m:>7.1f} {a.direction:>4} {a.altitude_m:>6.1f} "
                     f"{math.degrees(a.phase_rad):>9.1f} {a.entry_offset_s:>8.2f} "
                     f"{a.entry_lat_deg:>12.7f} {a.entry_lon_deg:>12.7f} {a.entry_heading_deg:>6.1f}")
    lines.append("(phase: angle about the circle centre at t = 0, CCW from east; hdg: compass at entry)")
    return "\n".join(lines)


def entry_error_line(plan, fleet) -> str:
    """What a common speed or radius error leaves of the missions' entry spacing."""
    e = fleet.entry_error_s
    verdict = ("within" if e <= plan.handoff_slack_s else "MORE than") + f" the handoff slack {_fmt_s(plan.handoff_slack_s)}"
    return (f"missions   worst entry error {e:.2f} s relative to the fleet if every aircraft flies "
            f"{100 * fleet.entry_error_speed_frac:g} % faster or slower and its loiters "
            f"{fleet.entry_error_radius_m:g} m wider or narrower than planned ({verdict}; "
            f"[autopilot] speed_uncertainty / radius_uncertainty_m)")


def _plan_from_vehicles(scenario, plan, args):
    """Plan again for where the vehicles stand, the heading they face and their loiter facts;
    say what was taken from them (stderr: stdout may be --json)."""
    from convoy_mav.dryrun.run import scenario_with_vehicle_facts
    from convoy_mav.export import LAUNCH_HEADING_TOLERANCE_DEG, LAUNCH_POSITION_TOLERANCE_M
    from convoy_mav.link.survey import launch_from_stands, scenario_with_launch, survey_vehicles
    from convoy_mav.plan import make_plan

    if args.ready_timeout < 0:
        from convoy_mav.errors import LinkError
        raise LinkError(f"--ready-timeout {args.ready_timeout:g}: expected >= 0 s")
    acs = [(a.name, a.sysid, a.autopilot) for a in plan.aircraft]
    stands, facts = survey_vehicles(list(args.connect), acs, timeout_s=args.ready_timeout, out=sys.stderr)
    lat, lon, alt, heading = launch_from_stands(stands, position_tolerance_m=LAUNCH_POSITION_TOLERANCE_M,
                                                heading_tolerance_deg=LAUNCH_HEADING_TOLERANCE_DEG)
    sc = scenario_with_vehicle_facts(scenario_with_launch(scenario, lat, lon, alt, heading), facts)
    head = f"heading {sc.launch.heading_deg:.0f} deg" if sc.launch.heading_deg is not None else "no heading read"
    print(f"convoy-mav plan: from the vehicles: launch {lat:.7f}, {lon:.7f} ({alt:.0f} m AMSL), {head}; "
          + ", ".join(f"{n}: {f.autopilot}" + (" SITL" if f.sitl_earth or f.sitl_pitot else "")
                      for n, f in facts.items()), file=sys.stderr)
    return make_plan(sc)


def run(args: argparse.Namespace) -> int:
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    plan = make_plan(scenario)
    if args.connect:
        plan = _plan_from_vehicles(scenario, plan, args)
    if args.timing is None:
        from convoy_mav.missions.build import default_timing

        args.timing = default_timing(plan)
    # write first: a reader that stops early (`| head`) must not cost the files
    warnings = list(plan.warnings)
    if args.out:
        from convoy_mav.export import write_plan_dir
        from convoy_mav.missions.build import build_fleet

        from convoy_mav.missions.build import for_timing

        fleet = build_fleet(plan)
        write_plan_dir(plan, Path(args.out), timing=args.timing, fleet=fleet)
        fleet = for_timing(plan, fleet, args.timing)
        warnings += [w for w in fleet.warnings if not (args.timing == "release" and "--timing release" in w)]
    for w in warnings:
        print(f"convoy-mav plan: warning: {w}", file=sys.stderr)
    if args.json:
        print(json.dumps(plan.to_dict(), indent=2, allow_nan=False))
    else:
        print(format_plan(plan))
        if args.out:
            from convoy_mav.export import crew_brief, crew_lines

            print(entry_error_line(plan, fleet))
            print("\n".join(crew_lines(crew_brief(plan, fleet))))
            from convoy_mav.missions.separation import plan_separation

            print("\n".join(plan_separation(plan, fleet).summary_lines()))
            from convoy_mav.missions.relief_brief import relief_for, relief_lines

            rp = relief_for(plan, fleet)
            if rp is not None:
                print("\n".join(relief_lines(rp, [ap.name for ap in plan.aircraft], plan.scenario.plan.watch_s,
                                             plan.scenario.aircraft.endurance_s)))
                rel = json.loads((Path(args.out) / "plan.json").read_text()).get("relief") or {}
                for line in rel.get("separation_lines") or []:
                    print(line.replace("separation", "reliefs   ", 1))
            print(f"wrote {args.out}")
    return 0
