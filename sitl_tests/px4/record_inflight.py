"""Record what PX4's own SITL does with a mission rewritten while it flies the loiter item
(sitl_tests/data/px4/inflight.json; see that folder's README.md).

Run inside a private network namespace, with PX4_SITL_DIR naming the built tree:

    PX4_SITL_DIR=/work/lab/px4/build/px4_sitl_default unshare -n bash -c \
        'ip link set lo up && exec python sitl_tests/px4/record_inflight.py --out sitl_tests/data/px4'

One fresh SIH fixed-wing instance (sysid 1) flies SMALL_SCENARIO (one aircraft, a 52.3 m circle
about 300 m north of the launch point) with its protection loiter commanded 20 % wide. Once it
flies the loiter item, probes, each followed by two laps (`--laps`) to measure the circle:
  set_current_cmd   MAV_CMD_DO_SET_MISSION_CURRENT on the loiter item: PX4's COMMAND_ACK
  upload_item0_current  the mission uploaded again as the plan files have it (item 0 marked
                    current, as every QGC/.waypoints mission is), loiter at the planned radius;
                    watched for ITEM0_FLY_S only
  mission_set_current  MISSION_SET_CURRENT back to the loiter item
  upload_loiter_current  uploaded with only the loiter item marked current, radius 20 % wide
  upload_none_current  uploaded with no item marked current, planned radius
Each probe's MISSION_CURRENT seqs, what PX4 said, and the flown radius per lap after it (fit to
GLOBAL_POSITION_INT about the commanded centre), in vehicle seconds, go in inflight.json, so CI
can fly the same probes (`ProbeRun`) on the fake PX4 and compare. The raw flight (inflight.tlog:
GLOBAL_POSITION_INT at 5 Hz, MISSION_CURRENT, HEARTBEAT, STATUSTEXT, COMMAND_ACK) is left in
--workdir with PX4's own logs.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from px4_sitl import GCS_URL, Px4Fleet, build_dir, build_problem, private_netns_problem  # noqa: E402
from record_fixtures import Recorder, Texts, wait_ready, arm_and_start, _jsonable  # noqa: E402

from convoy_mav.control.circle import fit_circle  # noqa: E402
from convoy_mav.geo import geodetic2enu  # noqa: E402
from convoy_mav.link.connection import Link  # noqa: E402
from convoy_mav.link.errors import CommandError  # noqa: E402
from convoy_mav.link.protocol import MissionClient, Timeouts  # noqa: E402

SMALL_SCENARIO = """\
name = "px4-small"
description = "One PX4 fixed-wing on a small circle about 300 m north of the launch point"

[convoy]
lat_deg = 47.4004
lon_deg = 8.5456
ground_alt_m = 0.0

[launch]
lat_deg = 47.397742
lon_deg = 8.545594
alt_amsl_m = 0.0

[sensor]
radius_m = 60.0

[aircraft]
count = 1
autopilot = "px4"
sysids = [1]
airspeed_mps = 15.0
max_bank_deg = 35.0
tracking_margin_m = 10.0
altitude_m = 60.0
min_airspeed_mps = 12.0
max_airspeed_mps = 17.0

[plan]
direction = "cw"
"""


def small_plan_dir(out: Path, factor: float = 1.2):
    """SMALL_SCENARIO planned into `out`, the protection loiter commanded `factor` x (the
    .waypoints only, as sitl_tests/control/test_inflight_dryrun.py does). Returns (plan.json
    dict, circle seq, items as commanded)."""
    import tomllib

    from convoy_mav.export import write_plan_dir
    from convoy_mav.formats import waypoints
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import parse_scenario

    sc = out.parent / "px4-small.toml"
    sc.write_text(SMALL_SCENARIO)
    write_plan_dir(make_plan(parse_scenario(tomllib.loads(SMALL_SCENARIO), source=str(sc))), out)
    doc = json.loads((out / "plan.json").read_text())
    ac = doc["aircraft"][0]
    seq = [it["seq"] for it in ac["timeline"]["items"] if it["role"] == "circle"][0]
    p = out / ac["files"]["waypoints"]
    items = waypoints.loads(p.read_text())
    items[seq] = replace(items[seq], param3=float(round(items[seq].param3 * factor)))
    p.write_text(waypoints.dumps(items))
    (out / ac["files"]["qgc_plan"]).unlink(missing_ok=True)
    return doc, seq, items


def with_radius(items, seq: int, radius_m: float, current_seq: int | None):
    """The mission with item `seq`'s radius set (sign kept) and only `current_seq` marked
    current (None: no item)."""
    out = [replace(it, current=1 if it.seq == current_seq else 0) for it in items]
    old = out[seq].param3
    out[seq] = replace(out[seq], param3=math.copysign(radius_m, old if old else 1.0))
    return out


ITEM0_FLY_S = 20.0          # vehicle s watched after the upload that marks the take-off current


class ProbeRun:
    """Probes on one vehicle behind `link`, timed in the vehicle's own seconds (time_boot_ms), so
    the same sequence runs on PX4 SITL (real time) and on a sped-up fake PX4 (the CI test)."""

    def __init__(self, link, client, seq: int, items, center: tuple[float, float], sysid: int = 1):
        self.link, self.c, self.seq, self.items, self.sysid = link, client, seq, items, sysid
        self.lat0, self.lon0 = center
        self.pos: list[tuple[float, float, float]] = []       # (vehicle s, east m, north m)
        self.flights: list[dict] = []

    def on_message(self, msg) -> None:
        if msg.get_type() == "GLOBAL_POSITION_INT" and msg.get_srcSystem() == self.sysid:
            e, n, _ = geodetic2enu(msg.lat / 1e7, msg.lon / 1e7, 0.0, self.lat0, self.lon0, 0.0)
            self.pos.append((msg.time_boot_ms / 1000.0, e, n))

    def ask_streams(self, interval_us: float) -> None:
        """GLOBAL_POSITION_INT and MISSION_CURRENT every interval_us (the fake PX4 times its
        streams in wall time: a sped-up one is asked for a shorter interval)."""
        for msg_id in (33, 42):
            self.link.send(lambda mav, m=msg_id: mav.command_long_send(
                self.sysid, 1, 511, 0, m, interval_us, 0, 0, 0, 0, 0))

    def now_s(self) -> float:
        return self.pos[-1][0] if self.pos else 0.0

    def seq_now(self):
        m = self.link.latest(self.sysid, "MISSION_CURRENT")
        return None if m is None else m.seq

    def speed_mps(self, window_s: float = 10.0) -> float:
        pts = [p for p in self.pos if p[0] >= self.now_s() - window_s]
        if len(pts) < 3:
            return 13.7
        d = sum(math.hypot(b[1] - a[1], b[2] - a[2]) for a, b in zip(pts, pts[1:]))
        return d / (pts[-1][0] - pts[0][0])

    def lap_s(self, radius_m: float) -> float:
        return 2.0 * math.pi * radius_m / self.speed_mps()

    def fly(self, seconds: float, what: dict) -> None:
        """Fly `seconds` of vehicle time, noting every MISSION_CURRENT seq change in what['seqs']."""
        end = self.now_s() + seconds
        last = None
        while self.now_s() < end:
            s = self.seq_now()
            if s != last:
                what.setdefault("seqs", []).append([round(self.now_s() - what["t_s"], 2), s])
                last = s
            time.sleep(0.02)

    def wait_join(self, timeout_s: float) -> float:
        deadline = time.monotonic() + timeout_s
        while self.seq_now() != self.seq:
            if time.monotonic() > deadline:
                raise RuntimeError(f"never reached the loiter item {self.seq}; seq {self.seq_now()}")
            time.sleep(0.02)
        return self.now_s()

    def probe(self, name: str, fly_radius_m: float, act, laps: float, fly_s: float | None = None) -> dict:
        p = {"name": name, "t_s": self.now_s(), "commanded_m": fly_radius_m, "seq_before": self.seq_now()}
        t_mono = time.monotonic()
        try:
            p["result"] = act()
        except CommandError as exc:
            p["result"] = f"CommandError result={exc.result}"
            p["command_result"] = exc.result
        p["done_after_s"] = round(self.now_s() - p["t_s"], 2)
        self.fly(fly_s if fly_s is not None else laps * self.lap_s(fly_radius_m) + 3.0, p)
        p["words"] = self.link.words(self.sysid, t_mono, max_severity=6)
        self.flights.append(p)
        return p

    def run(self, planned_cmd: float, wrong: float, laps: float, t_start_s: float,
            brief: tuple[str, ...] = ()) -> list[dict]:
        """The probes of the module docstring, once the vehicle flies the loiter item; those
        named in `brief` are followed by 5 s of flight only (no radius measured)."""
        seq, items, c = self.seq, self.items, self.c
        short = {name: 5.0 for name in brief}
        self.flights = [{"name": "wrong", "t_s": self.now_s(), "commanded_m": wrong}]
        self.fly(short.get("wrong", laps * self.lap_s(wrong) + 3.0), self.flights[-1])
        self.probe("set_current_cmd", wrong,
                   lambda: c.command(224, (seq, 0), "MAV_CMD_DO_SET_MISSION_CURRENT", retries=1), laps,
                   fly_s=short.get("set_current_cmd"))
        # where PX4 goes when the upload marks the take-off current: watched for ITEM0_FLY_S
        self.probe("upload_item0_current", planned_cmd,
                   lambda: c.upload(with_radius(items, seq, planned_cmd, current_seq=0)) and "uploaded", laps,
                   fly_s=ITEM0_FLY_S)
        self.probe("mission_set_current", planned_cmd, lambda: c.set_current(seq) or "MISSION_CURRENT seen", laps,
                   fly_s=short.get("mission_set_current"))
        self.probe("upload_loiter_current", wrong,
                   lambda: c.upload(with_radius(items, seq, wrong, current_seq=seq)) and "uploaded", laps)
        self.probe("upload_none_current", planned_cmd,
                   lambda: c.upload(with_radius(items, seq, planned_cmd, current_seq=None)) and "uploaded", laps)
        fl = self.flights
        for i, f in enumerate(fl):
            t_to = fl[i + 1]["t_s"] if i + 1 < len(fl) else self.now_s()
            f["laps"] = self.lap_radii(f["t_s"], t_to, self.lap_s(f["commanded_m"]))
            f["t_s"] = round(f["t_s"] - t_start_s, 2)
        return fl

    def lap_radii(self, t_from: float, t_to: float, lap_s: float) -> list[dict]:
        """Circle fits over consecutive laps (lap_s seconds) of [t_from, t_to] (vehicle s)."""
        a = np.array(self.pos)
        out = []
        t = t_from
        while t + 0.75 * lap_s <= t_to + 1e-6:
            k = (a[:, 0] >= t) & (a[:, 0] < min(t + lap_s, t_to))
            if k.sum() >= 10:
                cf = fit_circle(a[k, 1], a[k, 2])
                out.append({"t_s": [round(t - t_from, 1), round(min(t + lap_s, t_to) - t_from, 1)],
                            "radius_m": round(cf.radius_m, 2),
                            "center_offset_m": round(math.hypot(cf.center_east_m, cf.center_north_m), 2),
                            "rms_m": round(cf.rms_residual_m, 2)})
            t += lap_s
        return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/convoy-mav-px4-inflight"))
    ap.add_argument("--laps", type=float, default=2.0, help="laps flown after each probe")
    args = ap.parse_args(argv)
    for why in (build_problem(), private_netns_problem()):
        if why:
            print(f"record_inflight: {why}", file=sys.stderr)
            return 2
    subprocess.run(["rm", "-rf", str(args.workdir)], check=False)
    args.workdir.mkdir(parents=True)
    args.out.mkdir(parents=True, exist_ok=True)
    doc, seq, items = small_plan_dir(args.workdir / "plan")
    ac = doc["aircraft"][0]
    planned_cmd = float(ac["commanded_radius_m"])
    wrong = abs(items[seq].param3)
    texts = Texts()
    rec = Recorder(args.workdir / "inflight.tlog", 1)     # the raw flight, beside PX4's logs (not kept)
    run: ProbeRun | None = None

    def on_message(msg):
        texts(msg)
        rec(msg)
        if run is not None:
            run.on_message(msg)

    with Px4Fleet(build_dir(), 1, args.workdir / "px4", home=(doc["launch_lat_deg"], doc["launch_lon_deg"])) as fleet, \
            Link(GCS_URL, on_message=on_message) as link:
        fleet.quiet_streams(link)
        wait_ready(link, 1)
        c = MissionClient(link, 1, timeouts=Timeouts())
        run = ProbeRun(link, c, seq, items, (ac["center_lat_deg"], ac["center_lon_deg"]))
        run.ask_streams(100_000)
        c.upload(items)
        rec.on = True
        while not run.pos:
            time.sleep(0.1)
        t_start = run.now_s()
        arm_and_start(c)
        t_join = run.wait_join(240.0)
        print(f"on loiter item {seq} at T+{t_join - t_start:.1f} s, commanded {wrong:g} m", flush=True)
        flights = run.run(planned_cmd, wrong, args.laps, t_start)
        held = c.download()
        rec.close()
        log_tail = fleet.log_tail(0, 40)
    from convoy_mav.lab.px4 import commit_of
    summary = {
        "px4": {"commit": commit_of(build_dir()), "airframe": "10041 sihsim_airplane"},
        "scenario": SMALL_SCENARIO, "circle_seq": seq, "planned_radius_m": float(ac["radius_m"]),
        "planned_commanded_radius_m": planned_cmd, "wrong_commanded_radius_m": wrong,
        "center_lat_deg": ac["center_lat_deg"], "center_lon_deg": ac["center_lon_deg"],
        "mission_sent": [_jsonable(i) for i in items],
        "join_s": round(t_join - t_start, 2), "times": "vehicle seconds (time_boot_ms) after MISSION_START",
        "flights": flights, "read_back_current": [it.current for it in held],
        "statustexts": texts.since(1, 0.0)[-40:],
    }
    (args.out / "inflight.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps({f["name"]: [lp["radius_m"] for lp in f["laps"]] for f in flights}))
    print(log_tail)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
