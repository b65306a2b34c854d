"""Benchmark: upload and verify a mission to 1, 5 and 20 fake vehicles at 0 % and 20 % loss.

    python -m convoy_mav.link.bench [--counts 1,5,20] [--losses 0,0.2] [--items 10]
                                    [--autopilot ardupilot] [--backends pymavlink,upload,mavsdk,mavproxy]
    python -m convoy_mav.link.bench --command-only [--command-repeats 5] [--code-root DIR]

Rows, all against the same fake vehicles (convoy_mav.sim.fleet, loopback UDP, wall-clock
protocol timers), each timing every vehicle in parallel from the first message to the last
verified item (connections and discovery excluded):
- pymavlink: this package's mission client (upload, then download and compare);
- upload:    the whole `convoy-mav upload` path (backup download, upload, verify download);
- mavsdk:    MAVSDK 4.x MissionRaw upload_mission + download_mission;
- mavproxy:  MAVProxy `wp load` then `wp list` (one MAVProxy process per vehicle, commands on
             its stdin once it has seen the vehicle; verified from the file `wp list` saves).
The floor is the protocol's own: an n-item upload is n+1 request/answer exchanges
(COUNT->REQUEST, ITEM->REQUEST..., ITEM->ACK) and a download n+1 more (REQUEST_LIST->COUNT,
REQUEST_INT->ITEM...), so 2(n+1) round trips, with the round trip measured as
COMMAND_LONG -> COMMAND_ACK on the same fake vehicles.

Then the lossy-link target (`loss_target`): one vehicle at 20 % loss each way within 3x the
clean time, and at most 2x the clean case's datagrams sent per delivered item.

With --command-only, the whole-command target instead (`command_target`; `python -m
convoy_mav.bench` runs it too): `convoy-mav upload` as a new process, parameter check on, to 1
and 20 fake vehicles on a clean link, within 1 s and 1.5 s (median wall time; CPU time and load
average beside it, the CPU being shared).
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from convoy_mav.formats import waypoints
from convoy_mav.link.backends import MavsdkBackend, PymavlinkBackend
from convoy_mav.link.protocol import same_mission
from convoy_mav.missions.items import MissionItem, deg_to_e7

HOME = (-35.363262, 149.165237, 584.0)


def bench_mission(autopilot: str, n: int, tag: int) -> list[MissionItem]:
    """An n-item mission; `tag` changes the loiter radius so every run really writes."""
    lat0, lon0 = HOME[0], HOME[1]
    items = []
    if autopilot == "ardupilot":
        items.append(MissionItem(seq=0, command=16, frame=0, x=deg_to_e7(lat0), y=deg_to_e7(lon0), z=HOME[2]))
    items.append(MissionItem(seq=len(items), command=22, param1=15.0, z=60.0, x=deg_to_e7(lat0), y=deg_to_e7(lon0)))
    while len(items) < n - 1:
        i = len(items)
        items.append(MissionItem(seq=i, command=16, x=deg_to_e7(lat0 + i * 5e-4), y=deg_to_e7(lon0), z=80.0 + i))
    items.append(MissionItem(seq=n - 1, command=17, param3=-(120.0 + tag), x=deg_to_e7(lat0 + 0.01),
                             y=deg_to_e7(lon0), z=100.0))
    return items


def _parallel(fns) -> list:
    res = [None] * len(fns)

    def run(i, fn):
        try:
            res[i] = fn()
        except Exception as exc:       # a failed vehicle is a result, not a crash of the bench
            res[i] = exc

    ths = [threading.Thread(target=run, args=(i, fn), daemon=True) for i, fn in enumerate(fns)]
    for t in ths:
        t.start()
    for t in ths:
        t.join()
    return res


def loss_target(autopilot: str, n: int, repeats: int, loss: float = 0.2) -> tuple[list[str], bool]:
    """Target: upload + verify of one vehicle at `loss` within 3x the clean time (medians of
    `repeats` runs, each a new mission), sending at most 2x the clean case's datagrams per
    delivered item (means). Datagrams are the mission-protocol messages the client sends
    (MISSION_COUNT, items, REQUEST_LIST, item requests, ACKs, probes; not the 1 Hz heartbeat)."""
    from convoy_mav.sim.fleet import Fleet

    res = {}
    for p in (0.0, loss):
        times, per_item, failed = [], [], 0
        with Fleet(count=1, autopilot=autopilot, loss=p, seed=11) as fleet, \
                PymavlinkBackend(fleet.endpoints) as be:
            v = be.vehicles([fleet.vehicles[0].sysid], timeout_s=20)[fleet.vehicles[0].sysid]
            for k in range(repeats):
                items = bench_mission(autopilot, n, 1000 + k)
                s0 = v.client.sent
                t0 = time.monotonic()
                try:
                    v.upload(items)
                    ok = same_mission(items, v.download(), autopilot) is None
                except Exception:
                    ok = False
                times.append(time.monotonic() - t0)
                if ok:
                    per_item.append((v.client.sent - s0) / n)
                else:
                    failed += 1
        res[p] = (statistics.median(times), statistics.mean(per_item) if per_item else float("nan"), failed,
                  max(times))
    (tc, dc, fc, _), (tl, dl, fl, worst) = res[0.0], res[loss]
    ok = tl <= 3 * tc and dl <= 2 * dc and fc == 0 and fl == 0
    lines = [
        f"one vehicle, {n}-item {autopilot} mission, upload + verify, {repeats} runs each:",
        f"  clean    median {tc:6.3f} s   {dc:5.2f} datagrams sent per delivered item   failed {fc}",
        f"  {loss:.0%} loss median {tl:6.3f} s   {dl:5.2f} datagrams sent per delivered item   failed {fl}   "
        f"(slowest {worst:.3f} s)",
        f"  ratio    time {tl / tc:4.2f}x (target <= 3x)   datagrams per item {dl / dc:4.2f}x (target <= 2x)   "
        + ("target met" if ok else "TARGET MISSED"),
    ]
    return lines, ok


def run_backend(backend_cls, fleet, items, autopilot) -> tuple[float, int, str]:
    with backend_cls(fleet.endpoints) as be:
        vs = be.vehicles([v.sysid for v in fleet.vehicles], timeout_s=20)

        def one(v):
            v.upload(items)
            return same_mission(items, v.download(), autopilot)

        t0 = time.monotonic()
        res = _parallel([lambda v=v: one(v) for v in vs.values()])
        dt = time.monotonic() - t0
    ok = sum(1 for r in res if r is None)
    err = next((str(r) for r in res if r is not None), "")
    return dt, ok, err


def run_upload_command(fleet, items, autopilot, workdir: Path) -> tuple[float, int, str]:
    import json

    from convoy_mav.link.upload import upload_fleet

    plan = workdir / f"plan-{time.monotonic_ns()}"
    plan.mkdir()
    ac = []
    for v in fleet.vehicles:
        (plan / f"uav{v.sysid}.waypoints").write_text(waypoints.dumps(items))
        ac.append({"name": f"uav{v.sysid}", "sysid": v.sysid, "autopilot": autopilot,
                   "files": {"waypoints": f"uav{v.sysid}.waypoints", "qgc_plan": f"uav{v.sysid}.plan"}})
    (plan / "plan.json").write_text(json.dumps({"launch_lat_deg": HOME[0], "launch_lon_deg": HOME[1],
                                                "aircraft": ac}))
    t0 = time.monotonic()
    rep = upload_fleet(plan, fleet.endpoints, progress=False, discover_timeout_s=20)
    dt = time.monotonic() - t0          # includes discovery (~1 s: vehicles answer after our heartbeat)
    ok = sum(1 for o in rep.outcomes if o.status == "verified")
    err = next((o.reason for o in rep.outcomes if o.status != "verified"), "")
    return dt, ok, err


class _MavProxy:
    """One MAVProxy process on one vehicle, driven through its stdin."""

    def __init__(self, endpoint: str, state_dir: Path):
        self.state_dir = state_dir
        self.lines: list[str] = []
        self._cv = threading.Condition()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "MAVProxy.mavproxy", f"--master={endpoint}", "--default-modules=wp",
             f"--state-basedir={state_dir}"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for ln in self.proc.stdout:
            with self._cv:
                self.lines.append(ln)
                self._cv.notify_all()

    def wait_for(self, texts: tuple[str, ...], start: int, timeout_s: float) -> int | None:
        deadline = time.monotonic() + timeout_s
        with self._cv:
            while True:
                for i in range(start, len(self.lines)):
                    if any(t in self.lines[i] for t in texts):
                        return i
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    return None
                self._cv.wait(min(left, 0.1))

    def command(self, cmd: str) -> int:
        with self._cv:
            n = len(self.lines)
        self.proc.stdin.write(cmd + "\n")
        self.proc.stdin.flush()
        return n

    def close(self):
        try:
            self.proc.terminate()
            self.proc.wait(3)
        except Exception:
            self.proc.kill()
            self.proc.wait(3)


def run_mavproxy(fleet, items, autopilot, workdir: Path) -> tuple[float, int, str]:
    wp = workdir / f"mission-{time.monotonic_ns()}.waypoints"
    wp.write_text(waypoints.dumps(items))
    procs = []
    try:
        for v in fleet.vehicles:
            procs.append(_MavProxy(v.endpoint, workdir / f"mavproxy-{v.sysid}-{time.monotonic_ns()}"))
        for p in procs:
            if p.wait_for(("online system",), 0, 60) is None:
                return float("nan"), 0, "MAVProxy never saw the vehicle"

        def one(p: _MavProxy):
            start = p.command(f"wp load {wp}")
            i = p.wait_for(("Sent all", "MISSION_ACK: TYPE_MISSION: ACCEPTED"), start, 60)
            if i is None:
                return "wp load: not all items sent within 60 s"
            # the ACK may be lost on a lossy link (MAVProxy then says nothing more): wp list decides
            p.wait_for(("MISSION_ACK: TYPE_MISSION: ACCEPTED", "Flight plan received"), start, 1.5)
            start = p.command("wp list")
            i = p.wait_for(("Saved ",), start, 60)
            if i is None:
                return "wp list: not saved within 60 s"
            saved = p.lines[i].rsplit(" to ", 1)[-1].strip()      # "Saved 10 waypoints to PATH"
            got = waypoints.loads(Path(saved).read_text())
            return same_mission(items, got, autopilot)

        t0 = time.monotonic()
        res = _parallel([lambda p=p: one(p) for p in procs])
        dt = time.monotonic() - t0
    finally:
        for p in procs:
            p.close()
    ok = sum(1 for r in res if r is None)
    err = next((str(r) for r in res if r is not None), "")
    return dt, ok, err


def round_trip_s(fleet, samples: int = 40) -> float:
    """Median COMMAND_LONG (REQUEST_MESSAGE) -> COMMAND_ACK time to the first vehicle."""
    with PymavlinkBackend(fleet.endpoints[:1]) as be:
        v = be.vehicles([fleet.vehicles[0].sysid], timeout_s=20)[fleet.vehicles[0].sysid]
        times = []
        for _ in range(samples):
            t0 = time.monotonic()
            try:
                v.client.command(512, (1,), "MAV_CMD_REQUEST_MESSAGE", retries=0)
            except Exception:
                continue
            times.append(time.monotonic() - t0)
        return statistics.median(times) if times else float("nan")


# The whole `convoy-mav upload` command (a new process: imports, discovery, readiness, the
# parameter check, backup, upload, verify), parameter check on, on a clean link (issue 19)
COMMAND_TARGET_S = {1: 1.0, 20: 1.5}


def _command_plan_dir(root: Path, sysids: list[int], autopilot: str, n: int, tag: int) -> Path:
    """A plan directory for these sysids whose plan.json carries what the parameter check
    compares, at the fake ArduPlane's values (so the check reads everything and passes)."""
    import json

    plan = root / f"plan-{len(sysids)}-{tag}"
    plan.mkdir(parents=True)
    items = bench_mission(autopilot, n, tag)
    ac = []
    for s in sysids:
        (plan / f"uav{s}.waypoints").write_text(waypoints.dumps(items))
        ac.append({"name": f"uav{s}", "sysid": s, "autopilot": autopilot,
                   "files": {"waypoints": f"uav{s}.waypoints", "qgc_plan": f"uav{s}.plan"}})
    doc = {"launch_lat_deg": HOME[0], "launch_lon_deg": HOME[1], "launch_alt_amsl_m": HOME[2],
           "navl1_lim_bank_deg": 0.0, "navl1_period_s": 15.0, "roll_limit_deg": 45.0,
           "roll_time_constant_s": 0.5, "sitl_pitot": False, "sitl_earth": False, "aircraft": ac}
    (plan / "plan.json").write_text(json.dumps(doc))
    return plan


def _timed_process(argv: list[str], env: dict | None = None) -> tuple[float, float, int, str]:
    """(wall s, CPU s of the child, exit code, last stderr line) of one process."""
    import resource

    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    err = (proc.stderr.strip().splitlines() or [""])[-1]
    return wall, cpu, proc.returncode, err


def command_target(counts=(1, 20), repeats: int = 5, n: int = 10, autopilot: str = "ardupilot",
                   param_check_off: bool = True, code_root: str | None = None) -> tuple[list[str], bool]:
    """The whole `convoy-mav upload` command as a user runs it (`python -m convoy_mav upload DIR
    --connect ...` in a new process, timed from spawn to exit) to 1 and 20 fake vehicles on a
    clean link, each run a new mission (so it backs up, writes and verifies), parameter check
    on (and off, for comparison); plus the interpreter and import floor (`--help` of upload
    parses with everything upload imports). Target: median wall time within COMMAND_TARGET_S.
    Wall time is shared-CPU time: the CPU seconds and the load average are printed beside it.
    `code_root`: time the command of another source tree (a directory holding convoy_mav/, put
    first on the processes' PYTHONPATH; e.g. `git archive` of an older commit) against the same
    fake vehicles, for before/after figures."""
    from convoy_mav.sim.fleet import Fleet

    env = None
    if code_root is not None:
        if not (Path(code_root) / "convoy_mav" / "__init__.py").is_file():
            raise SystemExit(f"--code-root {code_root}: no convoy_mav/__init__.py in it")
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [str(Path(code_root).resolve())] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])))

    py = [sys.executable, "-m", "convoy_mav"]
    imports = [sys.executable, "-c", "import convoy_mav.cli as c; c.create_parser('upload'); "
               "import convoy_mav.link.upload, convoy_mav.link.signing, convoy_mav.link.vehicle_params"]
    workdir = Path(tempfile.mkdtemp(prefix="convoy-mav-cmd-bench-"))
    lines = [f"whole `convoy-mav upload` command, {n}-item {autopilot} mission, clean link, new process "
             f"each run, median of {repeats} (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)"
             + (f", code from {code_root}" if code_root else "") + ":"]
    ok = True
    tag = 5000
    try:
        if code_root is not None:          # an older tree may not have create_parser(only)
            imports = [sys.executable, "-c", "import convoy_mav.cli as c; c.create_parser(); "
                       "import convoy_mav.link.upload, convoy_mav.link.signing, convoy_mav.link.vehicle_params"]
        runs = [_timed_process(imports, env) for _ in range(repeats)]
        lines.append(f"  {'interpreter + imports':<34} wall {statistics.median(r[0] for r in runs):6.3f} s   "
                     f"cpu {statistics.median(r[1] for r in runs):6.3f} s")
        for count in counts:
            with Fleet(count=count, autopilot=autopilot, seed=count) as fleet:
                connects = sum((["--connect", e] for e in fleet.endpoints), [])
                sysids = [v.sysid for v in fleet.vehicles]
                for check in ((True, False) if param_check_off else (True,)):
                    walls, cpus, failed, err = [], [], 0, ""
                    for _ in range(repeats):
                        tag += 1
                        plan = _command_plan_dir(workdir, sysids, autopilot, n, tag)
                        argv = py + ["upload", str(plan), *connects] + ([] if check else ["--no-param-check"])
                        wall, cpu, rc, last = _timed_process(argv, env)
                        walls.append(wall)
                        cpus.append(cpu)
                        if rc != 0:
                            failed += 1
                            err = err or last
                    med = statistics.median(walls)
                    label = f"{count:2d} vehicle{'s' if count > 1 else ' '} param check {'on ' if check else 'off'}"
                    line = (f"  {label:<34} wall {med:6.3f} s   cpu {statistics.median(cpus):6.3f} s   "
                            f"(fastest {min(walls):.3f} s, slowest {max(walls):.3f} s)   failed {failed}")
                    if check and count in COMMAND_TARGET_S:
                        met = med <= COMMAND_TARGET_S[count] and failed == 0
                        ok = ok and met
                        line += f"   target <= {COMMAND_TARGET_S[count]:g} s " + ("met" if met else "MISSED")
                    lines.append(line + (f"   {err[:80]}" if err else ""))
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    return lines, ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m convoy_mav.link.bench", description=__doc__.splitlines()[0])
    ap.add_argument("--counts", default="1,5,20")
    ap.add_argument("--losses", default="0,0.2")
    ap.add_argument("--items", type=int, default=10)
    ap.add_argument("--autopilot", default="ardupilot", choices=("ardupilot", "px4"))
    ap.add_argument("--backends", default="pymavlink,upload,mavsdk,mavproxy")
    ap.add_argument("--target-repeats", type=int, default=15,
                    help="runs per case of the lossy-link target (0 skips it)")
    ap.add_argument("--command-repeats", type=int, default=5,
                    help="runs per case of the whole-command target (with --command-only)")
    ap.add_argument("--command-only", action="store_true",
                    help="only the whole `convoy-mav upload` command target (1 and 20 vehicles)")
    ap.add_argument("--code-root", metavar="DIR",
                    help="with --command-only: time the upload command of this source tree (DIR/convoy_mav), "
                         "e.g. `git archive COMMIT convoy_mav | tar -x -C DIR`, for a before/after comparison")
    args = ap.parse_args(argv)
    from convoy_mav.sim.fleet import Fleet

    if args.command_only:
        lines, met = command_target(repeats=max(1, args.command_repeats), n=args.items, autopilot=args.autopilot,
                                    code_root=args.code_root)
        print("\n".join(lines))
        return 0 if met else 1

    counts = [int(c) for c in args.counts.split(",")]
    losses = [float(x) for x in args.losses.split(",")]
    backends = args.backends.split(",")
    n = args.items
    workdir = Path(tempfile.mkdtemp(prefix="convoy-mav-bench-"))
    rows = []
    tag = 0
    try:
        for loss in losses:
            for count in counts:
                with Fleet(count=count, autopilot=args.autopilot, loss=loss, seed=count) as fleet:
                    rtt = round_trip_s(fleet)
                    floor = 2 * (n + 1) * rtt
                    rows.append((f"{loss:.0%}", count, "floor 2(n+1) x RTT", floor, None,
                                 f"RTT {rtt * 1e3:.2f} ms; upload alone (n+1) x RTT = {(n + 1) * rtt:.3f} s; "
                                 f"loss adds retries"))
                    for b in backends:
                        tag += 1
                        items = bench_mission(args.autopilot, n, tag)
                        if b == "pymavlink":
                            r = run_backend(PymavlinkBackend, fleet, items, args.autopilot)
                        elif b == "upload":
                            r = run_upload_command(fleet, items, args.autopilot, workdir)
                        elif b == "mavsdk":
                            r = run_backend(MavsdkBackend, fleet, items, args.autopilot)
                        elif b == "mavproxy":
                            r = run_mavproxy(fleet, items, args.autopilot, workdir)
                        else:
                            raise SystemExit(f"--backends: unknown {b!r}")
                        rows.append((f"{loss:.0%}", count, b, r[0], r[1], r[2][:70]))
                        print(f"  loss {loss:.0%} vehicles {count:3d} {b:10s} {r[0]:8.3f} s  "
                              f"verified {r[1]}/{count} {r[2][:60]}", file=sys.stderr, flush=True)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    print(f"\nupload + verify of a {n}-item {args.autopilot} mission, all vehicles in parallel "
          f"(fake vehicles, loopback UDP, {os.cpu_count()} CPUs)")
    print(f"{'loss':>5} {'vehicles':>8}  {'method':<20} {'time_s':>8}  {'verified':>8}  note")
    for loss, count, b, dt, ok, note in rows:
        verified = "-".center(8) if ok is None else f"{ok:>4}/{count:<3}"
        print(f"{loss:>5} {count:>8}  {b:<20} {dt:8.3f}  {verified}  {note}")
    met = True
    if args.target_repeats > 0:
        lines, met = loss_target(args.autopilot, n, args.target_repeats)
        print()
        print("\n".join(lines))
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
