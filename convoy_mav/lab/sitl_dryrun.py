"""`python -m convoy_mav.lab.sitl_dryrun SCENARIO [--start common] ...`: the dry run on ArduPlane SITL.

Starts one ArduPlane SITL instance per aircraft of the scenario (home where the plan's crew brief
launches it: the launch point, every aircraft lined up on the one runway heading; wind from the scenario's [wind] set as SIM_WIND_SPD /
SIM_WIND_DIR), inside a private network namespace, then runs exactly what a user runs against
vehicles of their own: `convoy-mav dryrun SCENARIO --connect tcp:127.0.0.1:5760 --connect ...`.
Needs ARDUPLANE (see lab.arduplane).
"""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path

from convoy_mav.errors import ConvoyMavError
from convoy_mav.lab.arduplane import ArduPlaneFleet
from convoy_mav.lab.netns import enter_private_netns


# ArduPlane refuses to arm a mission holding a DO_LAND_START while RTL_AUTOLAND is 0, its default
# ("PreArm: DO_LAND_START set and RTL_AUTOLAND disabled", AP_Arming_Plane::mission_checks), and
# every mission carries its way home behind one (missions.landing): a crew sets it, as here; 2: an
# RTL goes straight to the landing sequence too (MAV_CMD_DO_LAND_START works with any value).
RTL_AUTOLAND = 2.0
# plane.parm's battery monitor (BATT_MONITOR 4) counts SITL's draw (50 A x throttle^2) against
# ArduPilot's default 3300 mAh: empty in ~17 min at cruise, and `start` reports an aircraft under
# its 25 % reserve as lost. The lab's flights are not battery tests: a battery for ~2 h
BATT_CAPACITY_MAH = 25000.0


def sitl_params_for(plan, extra: dict[str, float] | None = None) -> dict[str, float]:
    """SITL parameters that make the simulated world the scenario's (its wind) and the aircraft
    what a crew sets up for these missions (RTL_AUTOLAND, a battery for the flight)."""
    p: dict[str, float] = {"RTL_AUTOLAND": RTL_AUTOLAND, "BATT_CAPACITY": BATT_CAPACITY_MAH}
    w = plan.scenario.wind
    if w is not None and w.speed_mps > 0:
        p["SIM_WIND_SPD"] = float(w.speed_mps)
        p["SIM_WIND_DIR"] = float(w.from_deg)
    return p | dict(extra or {})


def crew_stand(plan) -> tuple[float, float, float, float]:
    """Where the plan's crew brief (plan.json `crew`, export.crew_brief) stands every aircraft:
    (lat deg, lon deg, alt m AMSL, the one runway heading deg). The heading is the plan's runway
    (plan.launch_heading_deg: [launch] heading_deg, or the plan's pick, stated); a plan without
    one takes the crew brief's, built from the missions as plan.json's is."""
    heading = getattr(plan, "launch_heading_deg", None)
    if heading is None:
        from convoy_mav.export import crew_brief
        from convoy_mav.missions.build import build_missions

        heading = crew_brief(plan, build_missions(plan)[0])["heading_deg"]
    return (float(plan.launch_lat_deg), float(plan.launch_lon_deg), float(plan.launch_alt_amsl_m),
            float(heading) % 360.0)


def crew_stand_of(plan_doc: dict) -> list[tuple[float, float, float, float]]:
    """The same from a plan.json: per aircraft in sysid order (lat, lon, alt AMSL, heading), from
    its `crew` brief; a plan.json without one stands them at its launch point on heading 0."""
    crew = plan_doc.get("crew") or {}
    heading = float(crew.get("heading_deg") or 0.0)
    rows = {r.get("name"): r for r in crew.get("launch") or []}
    out = []
    for a in sorted(plan_doc.get("aircraft") or [], key=lambda a: int(a.get("sysid") or 0)):
        r = rows.get(a.get("name")) or {}
        out.append((float(r.get("lat_deg", plan_doc["launch_lat_deg"])), float(r.get("lon_deg", plan_doc["launch_lon_deg"])),
                    float(r.get("alt_amsl_m", plan_doc["launch_alt_amsl_m"])), heading))
    return out


def fleet_for(plan, *, speedup: float = 10.0, params: dict[str, float] | None = None,
              keep_dir: str | Path | None = None, vehicles: int | None = None) -> ArduPlaneFleet:
    """An ArduPlane SITL fleet set up as the plan expects (sysids, wind), every aircraft standing
    where the plan's crew brief launches it and lined up on its one runway heading, as a ground
    crew would (never on per-aircraft headings only the plan knows)."""
    home = crew_stand(plan)
    n = vehicles if vehicles is not None else vehicles_for(plan)   # (vehicles: the caller's vehicles_for)
    return ArduPlaneFleet(n, sysid_base=plan.aircraft[0].sysid, home=home,
                          headings_deg=[home[3]] * n, speedup=speedup,
                          params=sitl_params_for(plan, params), keep_dir=keep_dir)


def vehicles_for(plan) -> int:
    """Vehicles the plan flies: its aircraft, and each relief of a watch longer than a battery
    (missions.relief_sorties: a relief is a vehicle of its own)."""
    if not (getattr(plan.scenario.aircraft, "endurance_s", None) and getattr(plan.scenario.plan, "watch_s", None)):
        return plan.n_aircraft
    from convoy_mav.missions.build import build_missions
    from convoy_mav.missions.relief_brief import relief_for

    rp = relief_for(plan, build_missions(plan, timing="release")[0])
    return plan.n_aircraft + (len(rp.reliefs()) if rp is not None else 0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m convoy_mav.lab.sitl_dryrun", description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario")
    ap.add_argument("--speedup", type=float, default=10.0, help="SITL speed-up (default 10)")
    ap.add_argument("--keep-dir", help="keep the SITL working directories (logs) here")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="extra SITL parameter at boot; repeatable")
    ap.add_argument("--lose", action="append", default=[], metavar="NAME=SECONDS",
                    help="kill this aircraft's SITL SECONDS after T0 (the first take-off, on its clock), and "
                    "tell the dry run (its --lose); repeatable")
    args, rest = ap.parse_known_args(argv)
    from convoy_mav.cli import main as cli_main
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import load_scenario

    extra = {}
    for p in args.param:
        k, sep, v = p.partition("=")
        try:
            if not sep or not k.strip():
                raise ValueError
            extra[k.strip()] = float(v)
        except ValueError:
            print(f"sitl_dryrun: --param {p!r}: expected NAME=NUMBER", file=sys.stderr)
            return 2
    try:
        plan = make_plan(load_scenario(args.scenario))
    except (ConvoyMavError, OSError) as exc:
        print(f"sitl_dryrun: {exc}", file=sys.stderr)
        return 2
    stand = crew_stand(plan)
    n_vehicles = vehicles_for(plan)      # plans the reliefs once: printed, then started
    print(f"sitl_dryrun: {n_vehicles} ArduPlane SITL at {stand[0]:.7f}, {stand[1]:.7f} ({stand[2]:.0f} m AMSL), "
          f"lined up on {stand[3]:.0f} deg ({getattr(plan, 'launch_heading_from', 'the crew brief')}), "
          f"speed-up {args.speedup:g}", flush=True)
    enter_private_netns()
    lose = {}
    names = [a.name for a in plan.aircraft]
    for item in args.lose:
        k, sep, v = item.partition("=")
        try:
            if not sep or k not in names:
                raise ValueError
            lose[k] = float(v)
        except ValueError:
            print(f"sitl_dryrun: --lose {item!r}: expected NAME=SECONDS, NAME one of {', '.join(names)}", file=sys.stderr)
            return 2
    with fleet_for(plan, speedup=args.speedup, params=extra, keep_dir=args.keep_dir, vehicles=n_vehicles) as fleet:
        conns = [x for ep in fleet.endpoints for x in ("--connect", ep)]
        stop = threading.Event()
        killer = None
        if lose:
            killer = threading.Thread(target=_take_out, args=(fleet, names, lose, stop), daemon=True)
            killer.start()
        try:
            return cli_main(["dryrun", args.scenario, *conns, *rest,
                             *[x for k, v in lose.items() for x in ("--lose", f"{k}={v:g}")]])
        finally:
            stop.set()
            if killer is not None:
                killer.join(5)


def _take_out(fleet, names: list[str], lose: dict[str, float], stop: threading.Event) -> None:
    """Watch the first aircraft on its second MAVLink port (SITL's SERIAL1, TCP port + 2): T0 is
    when it arms; kill each named instance when that aircraft's own clock is `lose` past T0."""
    from pymavlink import mavutil

    port = fleet.instances[0].port + 2
    m = None
    while m is None and not stop.is_set():
        try:
            m = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=250, autoreconnect=True)
        except OSError:
            stop.wait(1.0)
    t0 = None
    todo = dict(lose)
    asked = False
    while todo and not stop.is_set():
        msg = m.recv_match(type=["HEARTBEAT", "SYSTEM_TIME"], blocking=True, timeout=0.5)
        if msg is None:
            continue
        if not asked and msg.get_type() == "HEARTBEAT":
            # SYSTEM_TIME (stream EXTRA3) on this port, which nobody else asks for
            m.mav.request_data_stream_send(msg.get_srcSystem(), 1, mavutil.mavlink.MAV_DATA_STREAM_ALL, 2, 1)
            asked = True
        if msg.get_type() == "HEARTBEAT" and t0 is None and msg.type != 6 and msg.base_mode & 128:
            t0 = -1.0                              # armed: the next SYSTEM_TIME is T0
        elif msg.get_type() == "SYSTEM_TIME":
            t = msg.time_boot_ms / 1000.0
            if t0 == -1.0:
                t0 = t
            elif t0 is not None:
                for name, at in list(todo.items()):
                    if t - t0 >= at:
                        fleet.take_out(names.index(name))
                        del todo[name]
                        print(f"sitl_dryrun: {name} taken out at +{t - t0:.0f} s (its SITL killed)", flush=True)
    m.close()


if __name__ == "__main__":
    sys.exit(main())
