"""`python -m convoy_mav.lab.record OUTDIR`: record the ArduPlane SITL fixtures of sitl_tests/data/arduplane.

Each fixture is a real flight of ArduPilot's ArduPlane SITL, flown the way a user flies it:
`convoy-mav dryrun SCENARIO --connect ... --start common` (every aircraft armed normally once its
pre-arm checks pass, all switched to AUTO at one instant, nothing steered after). Kept per
fixture: the scenario, plan.json and the uploaded .waypoints, the dry run's report.json, and its
telemetry.tlog trimmed to the message types the tests read. `speed-steps/` adds DO_CHANGE_SPEED
steps flown by the sea-level aircraft after its dry run, with the commands' vehicle times.

Needs ARDUPLANE (see lab.arduplane); runs inside a private network namespace it enters itself.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

from convoy_mav.lab.netns import enter_private_netns

KEEP_TYPES = frozenset({"HEARTBEAT", "GLOBAL_POSITION_INT", "VFR_HUD", "MISSION_CURRENT",
                        "MISSION_ITEM_REACHED", "COMMAND_ACK", "STATUSTEXT", "HOME_POSITION", "SYS_STATUS"})
REPO = Path(__file__).resolve().parents[2]
SPEED_STEPS_MPS = (18.0, 26.0, 22.0)     # DO_CHANGE_SPEED airspeeds, one every SPEED_STEP_S
SPEED_STEP_S = 60.0                      # vehicle seconds


def trim_tlog(src: Path, dst: Path, types=KEEP_TYPES, sysids: tuple[int, ...] | None = None,
              until_s: float | None = None) -> int:
    """Copy the records of `types` (from `sysids` only, if given; stamped before `until_s`, tlog
    seconds, if given) from one .tlog to another (pymavlink reads, TlogWriter writes)."""
    from pymavlink import mavutil

    from convoy_mav.formats.tlog import TlogWriter

    n = 0
    mlog = mavutil.mavlink_connection(str(src), notimestamps=False)
    try:
        with TlogWriter(dst) as w:
            while True:
                m = mlog.recv_match(type=list(types))
                if m is None:
                    break
                if sysids is not None and m.get_srcSystem() not in sysids:
                    continue
                if until_s is not None and m._timestamp >= until_s:
                    continue
                w.write(m.get_msgbuf(), int(round(m._timestamp * 1e6)))
                n += 1
    finally:
        mlog.close()
    return n


def _keep_dryrun(run_dir: Path, dst: Path, scenario_text: str) -> None:
    dst.mkdir(parents=True, exist_ok=True)
    (dst / "scenario.toml").write_text(scenario_text)
    shutil.copy(run_dir / "plan" / "plan.json", dst / "plan.json")
    for wp in sorted((run_dir / "plan").glob("*.waypoints")):
        shutil.copy(wp, dst / wp.name)
    shutil.copy(run_dir / "report.json", dst / "report.json")
    trim_tlog(run_dir / "telemetry.tlog", dst / "telemetry.tlog")


def _speed_steps(endpoint: str, sysid: int, dst: Path) -> None:
    """DO_CHANGE_SPEED steps on an aircraft loitering on its circle, recorded as a .tlog."""
    from convoy_mav.dryrun.recorder import TelemetryRecorder
    from convoy_mav.link.connection import GroundStation
    from convoy_mav.link.protocol import MissionClient

    dst.mkdir(parents=True, exist_ok=True)
    sent = []
    with TelemetryRecorder(dst / "telemetry.tlog") as rec, GroundStation([endpoint], on_message=rec) as gs:
        link, info = gs.require([sysid], timeout_s=10.0)[sysid]
        cl = MissionClient(link, sysid, info.compid)
        for msg_id in (33, 74):            # GLOBAL_POSITION_INT, VFR_HUD at 5 Hz
            cl.command(511, (msg_id, 200000), "MAV_CMD_SET_MESSAGE_INTERVAL")

        def now_s() -> float:
            m = link.latest(sysid, "GLOBAL_POSITION_INT")
            return m.time_boot_ms / 1000.0

        time.sleep(1.0)
        t = now_s() + 10.0
        for v in (*SPEED_STEPS_MPS, None):
            while now_s() < t:
                time.sleep(0.02)
            if v is None:
                break
            sent.append({"t_boot_s": round(now_s(), 3), "airspeed_mps": v})
            cl.command(178, (0, v, -1), "MAV_CMD_DO_CHANGE_SPEED")
            t += SPEED_STEP_S
    (dst / "commands.json").write_text(json.dumps({"sysid": sysid, "do_change_speed": sent}, indent=2) + "\n")
    raw = dst / "telemetry.tlog"
    tmp = dst / "raw.tlog"
    raw.rename(tmp)
    trim_tlog(tmp, raw)
    tmp.unlink()


def record(out: Path, names: list[str] | None = None, speedup: float = 10.0, log=print) -> None:
    from convoy_mav.dryrun.run import DryRunOptions, run_dryrun
    from convoy_mav.lab.scenarios import FIXTURE_FLIGHTS, scenario_toml
    from convoy_mav.lab.sitl_dryrun import fleet_for
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import load_scenario

    flights = {"default-common": (REPO / "missions" / "default.toml").read_text()}
    flights |= {n: scenario_toml(n, **kw) for n, kw in FIXTURE_FLIGHTS.items()}
    enter_private_netns()
    for name, text in flights.items():
        if names and name not in names:
            continue
        with tempfile.TemporaryDirectory(prefix="convoy-mav-record-") as tmp:
            sc = Path(tmp) / f"{name}.toml"
            sc.write_text(text)
            plan = make_plan(load_scenario(sc))
            log(f"{name}: {plan.n_aircraft} ArduPlane SITL at {plan.launch_alt_amsl_m:g} m AMSL, {speedup:g}x")
            with fleet_for(plan, speedup=speedup) as fleet:
                rep = run_dryrun(sc, Path(tmp) / "run", DryRunOptions(connect=tuple(fleet.endpoints), start="common",
                                                                   laps=6.0 if plan.n_aircraft == 1 else 4.0),
                                 log=log)
                log(f"{name}: coverage {rep.get('coverage', {}).get('covered_fraction')}, "
                    f"{'PASS' if rep.get('passed') else 'FAIL'}")
                _keep_dryrun(Path(tmp) / "run", out / name, text)
                if name == "single-field0":
                    _speed_steps(fleet.endpoints[0], plan.aircraft[0].sysid, out / "speed-steps")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m convoy_mav.lab.record", description=__doc__.split("\n\n")[0])
    ap.add_argument("out", help="fixture directory (e.g. sitl_tests/data/arduplane)")
    ap.add_argument("--only", action="append", help="record only this fixture; repeatable")
    ap.add_argument("--speedup", type=float, default=10.0)
    args = ap.parse_args(argv)
    record(Path(args.out), args.only, args.speedup)
    return 0


if __name__ == "__main__":
    sys.exit(main())
