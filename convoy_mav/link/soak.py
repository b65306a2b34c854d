"""Upload soak: many randomized `upload_fleet` runs, each judged by an independent read-back.

    python -m convoy_mav.link.soak [--trials 1000] [--seed 1] [--jobs 2]
    python -m convoy_mav.link.soak --connect tcp:127.0.0.1:5760 [--connect ...] --trials 50

Fake vehicles (default): every trial starts its own fleet of 1-3 fake ArduPilot or PX4 vehicles
(convoy_mav.sim, loopback UDP), each on its own link or all behind one shared link, with datagram
loss 0-50 % each way, duplication, reordering, and in some trials a link dropped or a vehicle
rebooted in the middle of the transfer (optionally booting again like ArduPlane: no home,
NO_SPACE for a moment). Each vehicle holds an old mission of its own; the whole `convoy-mav upload`
path (backup, upload, verify, restore) puts a new mission of its own on each.

`--connect`: vehicles the user runs (ArduPilot SITL, PX4 SITL, a bench autopilot). The soak sits
between them and the ground side as a relay that drops, duplicates and reorders whole MAVLink
frames and cuts the link mid-transfer; vehicles are not rebooted. Old missions are put on by a
clean upload through the relay's second, fault-free port, which also does the read-back.

The read-back is independent of the upload's own verification: fake vehicles are read from their
stored state (not over MAVLink); user-run vehicles are downloaded over the fault-free port by a
separate ground station (system id 254). Each vehicle's outcome:
  verified      upload_fleet says verified and the vehicle holds its new mission
  restored      upload_fleet says failed, names an error, and the vehicle holds its old mission
  refused       the pre-checks refused (nothing written) and the vehicle holds its old mission
  mixed         the vehicle holds neither its old nor its new mission
  misdelivered  it holds another vehicle's mission, or the report contradicts what it holds
  hang          upload_fleet did not return within HANG_S
Target: 0 mixed, 0 misdelivered, 0 hangs. Not a timed test (1000 trials take tens of minutes);
`--trials 5` is a smoke run (a CI test does that).
"""

from __future__ import annotations

import argparse
import io
import json
import os
import random
import statistics
import sys
import tempfile
import threading
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from convoy_mav.errors import ConvoyMavError
from convoy_mav.formats import waypoints
from convoy_mav.link.protocol import same_mission
from convoy_mav.missions.items import MissionItem, deg_to_e7

HANG_S = 120.0            # seconds: an upload_fleet call longer than this is a hang
OUTCOMES = ("verified", "restored", "refused", "mixed", "misdelivered", "hang")
HOME = (-35.363262, 149.165237, 584.0)


@dataclass(frozen=True)
class Trial:
    index: int
    autopilot: str
    vehicles: int
    shared: bool              # all vehicles behind one link
    loss: float               # each way
    duplicate: float
    reorder: float
    event: str                # "none" | "drop" | "reboot"
    event_at_item: int        # the event fires once the victim has taken this many items
    drop_s: float             # link drop length (s)
    boot_s: float             # after a reboot: simulated seconds without home (0: ready at once)
    old_items: tuple[int, ...]
    new_items: tuple[int, ...]

    @property
    def kind(self) -> str:
        return f"{self.autopilot:<9} {'shared' if self.shared else 'separate':<8} {self.event}"


def make_trial(index: int, rng: random.Random, autopilot: str | None = None, vehicles: int | None = None,
               allow_reboot: bool = True) -> Trial:
    n = vehicles or rng.choice((1, 1, 2, 3))
    events = ("none", "none", "drop", "reboot") if allow_reboot else ("none", "none", "drop")
    event = rng.choice(events)
    return Trial(
        index=index, autopilot=autopilot or rng.choice(("ardupilot", "px4")), vehicles=n,
        shared=n > 1 and rng.random() < 0.5, loss=round(rng.uniform(0.0, 0.5), 3),
        duplicate=round(rng.uniform(0.0, 0.2), 3) if rng.random() < 0.5 else 0.0,
        reorder=round(rng.uniform(0.0, 0.2), 3) if rng.random() < 0.5 else 0.0,
        event=event, event_at_item=rng.randint(1, 4), drop_s=round(rng.uniform(0.5, 12.0), 2),
        boot_s=rng.choice((0.0, 0.0, 4.0)),
        old_items=tuple(rng.randint(3, 25) for _ in range(n)),
        new_items=tuple(rng.randint(3, 25) for _ in range(n)))


def mission(autopilot: str, n: int, tag: int, home=HOME) -> list[MissionItem]:
    """An n-item mission; `tag` (unique per vehicle and old/new) is written into every item's
    altitude and the loiter radius, so any two missions of a trial differ item by item."""
    lat0, lon0 = home[0], home[1]
    items = []
    if autopilot == "ardupilot":
        items.append(MissionItem(seq=0, command=16, frame=0, x=deg_to_e7(lat0), y=deg_to_e7(lon0), z=home[2]))
    items.append(MissionItem(seq=len(items), command=22, param1=15.0, z=60.0 + tag,
                             x=deg_to_e7(lat0), y=deg_to_e7(lon0)))
    while len(items) < n - 1:
        i = len(items)
        items.append(MissionItem(seq=i, command=16, x=deg_to_e7(lat0 + i * 3e-4), y=deg_to_e7(lon0 + tag * 1e-5),
                                 z=80.0 + i + tag))
    items.append(MissionItem(seq=n - 1, command=17, param3=-(100.0 + tag), x=deg_to_e7(lat0 + 0.01),
                             y=deg_to_e7(lon0), z=100.0 + tag))
    return items[:max(n, 2)]


def write_plan(root: Path, autopilot: str, sysids: list[int], new: list[list[MissionItem]],
               launch=HOME) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    ac = []
    for i, (sid, items) in enumerate(zip(sysids, new)):
        name = f"uav{i + 1}"
        (root / f"{name}.waypoints").write_text(waypoints.dumps(items))
        ac.append({"name": name, "sysid": sid, "autopilot": autopilot,
                   "files": {"waypoints": f"{name}.waypoints", "qgc_plan": f"{name}.plan"}})
    (root / "plan.json").write_text(json.dumps({"launch_lat_deg": launch[0], "launch_lon_deg": launch[1],
                                                "aircraft": ac}))
    return root


def judge(autopilot: str, status: str | None, reason: str, holds: list[MissionItem] | None,
          mine_old, mine_new, others) -> str:
    """One vehicle's outcome from what the report says and what the read-back holds."""
    if status is None:
        return "hang"
    if holds is None:
        return "mixed"                 # could not be read back: not proven intact
    is_new = same_mission(mine_new, holds, autopilot) is None
    is_old = same_mission(mine_old, holds, autopilot) is None
    if not is_new and not is_old and any(same_mission(o, holds, autopilot) is None for o in others):
        return "misdelivered"
    if status == "verified":
        return "verified" if is_new else "misdelivered"
    if status == "refused":
        return "refused" if is_old else ("misdelivered" if is_new else "mixed")
    if is_old and reason:
        return "restored"
    if is_new:
        return "verified-late"         # failed on the link but holds the new mission (report says so)
    return "mixed"


@dataclass
class TrialResult:
    trial: Trial
    outcomes: list[str] = field(default_factory=list)
    seconds: float = 0.0
    errors: list[str] = field(default_factory=list)


def _upload_in_thread(fn) -> tuple[object | None, BaseException | None, bool]:
    box: dict = {}

    def run():
        try:
            box["rep"] = fn()
        except BaseException as exc:      # a refusal is a result; anything else is reported
            box["exc"] = exc

    th = threading.Thread(target=run, name="soak upload", daemon=True)
    th.start()
    th.join(HANG_S)
    return box.get("rep"), box.get("exc"), th.is_alive()


def _statuses(rep, exc, hung, n: int) -> tuple[list[str | None], list[str], list[str]]:
    if hung:
        return [None] * n, [""] * n, ["hang"]
    if exc is not None:
        from convoy_mav.link.errors import PrecheckError, VehicleNotFoundError
        if isinstance(exc, (PrecheckError, VehicleNotFoundError)):
            return ["refused"] * n, [str(exc)] * n, []
        return ["failed"] * n, [f"{type(exc).__name__}: {exc}"] * n, [f"{type(exc).__name__}: {exc}"]
    return ([o.status for o in rep.outcomes], [o.reason for o in rep.outcomes],
            [f"{o.name}: {o.reason}" for o in rep.outcomes if o.status != "verified"])


def run_fake_trial(t: Trial) -> TrialResult:
    from convoy_mav.link.upload import upload_fleet
    from convoy_mav.sim.fleet import Fleet
    from convoy_mav.sim.protocol import WireItem

    res = TrialResult(t)
    base = 10 * t.index % 100
    olds = [mission(t.autopilot, n, base + 2 * i) for i, n in enumerate(t.old_items)]
    news = [mission(t.autopilot, n, base + 2 * i + 1) for i, n in enumerate(t.new_items)]
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="convoy-mav-soak-") as tmp, \
            Fleet(count=t.vehicles, autopilot=t.autopilot, loss=t.loss, duplicate=t.duplicate,
                  reorder=t.reorder, shared_port=t.shared, seed=t.index, telemetry=True) as fleet:
        for fv, old in zip(fleet.vehicles, olds):
            fv.load_mission([WireItem(**{k: getattr(i, k) for k in WireItem.__dataclass_fields__}) for i in old])
        plan = write_plan(Path(tmp) / "plan", t.autopilot, [fv.sysid for fv in fleet.vehicles], news)
        stop = threading.Event()
        victim = fleet.vehicles[0]

        def saboteur():
            # fire once the victim is in the middle of receiving its new mission
            while not stop.is_set():
                taken = victim.call(lambda v: v.protocol.transfer.next_seq
                                    if v.protocol.transfer is not None and v.protocol.transfer.kind == "upload"
                                    else -1)
                if taken >= min(t.event_at_item, t.new_items[0] - 1):
                    if t.event == "drop":
                        victim.drop_link(t.drop_s)
                    else:
                        if t.boot_s:
                            victim.call(lambda v: setattr(v, "config", _with_boot(v.config, t.boot_s)))
                        victim.reboot()
                    return
                stop.wait(0.002)

        sab = None
        if t.event != "none":
            sab = threading.Thread(target=saboteur, name="soak saboteur", daemon=True)
            sab.start()
        endpoints = fleet.endpoints[:1] if t.shared else fleet.endpoints
        rep, exc, hung = _upload_in_thread(lambda: upload_fleet(
            plan, endpoints, progress=False, discover_timeout_s=15, home_timeout_s=30, out=io.StringIO()))
        stop.set()
        if sab is not None:
            sab.join(2)
        res.seconds = time.monotonic() - t0
        statuses, reasons, res.errors = _statuses(rep, exc, hung, t.vehicles)
        for i, fv in enumerate(fleet.vehicles):
            holds = [MissionItem(**{k: getattr(w, k) for k in MissionItem.__dataclass_fields__})
                     for w in fv.mission]
            others = [m for j, m in enumerate(olds + news) if j not in (i, t.vehicles + i)]
            res.outcomes.append(judge(t.autopilot, statuses[i], reasons[i], holds, olds[i], news[i], others))
    return res


def _with_boot(cfg, boot_s: float):
    from dataclasses import replace
    return replace(cfg, boot_s=boot_s)


# -- vehicles the user runs: a fault-injecting relay in front of them ---------------------------
class FaultRelay:
    """Between ground and one user-run vehicle: the ground side connects to `faulty_port`
    (udpout:127.0.0.1:PORT), whose traffic is dropped / duplicated / reordered frame by frame
    and can be cut (`cut(seconds)`); `clean_port` carries the same vehicle without faults."""

    def __init__(self, vehicle_url: str, rng: random.Random):
        from pymavlink import mavutil

        from convoy_mav.link.connection import parse_endpoint

        ep = parse_endpoint(vehicle_url)
        self.vehicle = mavutil.mavlink_connection(ep.url if ep.kind != "serial" else ep.address,
                                                  source_system=253, source_component=1)
        self.vehicle.mav.robust_parsing = True
        import socket
        self.sides = {}
        for name in ("faulty", "clean"):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.settimeout(0.01)
            self.sides[name] = [s, None]        # socket, last ground address
        self.rng = rng
        self.loss = self.duplicate = self.reorder = 0.0
        self.cut_until = 0.0
        self.items_seen = 0                      # MISSION_ITEM(_INT) frames the ground sent
        self.held: list[tuple[float, bytes, str]] = []   # (due, frame, direction) reordered frames
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._from_vehicle, daemon=True, name="soak relay v"),
                         threading.Thread(target=self._from_ground, daemon=True, name="soak relay g")]
        for th in self._threads:
            th.start()

    @property
    def faulty_port(self) -> int:
        return self.sides["faulty"][0].getsockname()[1]

    @property
    def clean_port(self) -> int:
        return self.sides["clean"][0].getsockname()[1]

    def set_faults(self, loss: float, duplicate: float, reorder: float) -> None:
        with self._lock:
            self.loss, self.duplicate, self.reorder = loss, duplicate, reorder
            self.items_seen = 0

    def cut(self, seconds: float) -> None:
        self.cut_until = time.monotonic() + seconds

    def _faulty(self, data: bytes, send) -> None:
        now = time.monotonic()
        if now < self.cut_until:
            return
        with self._lock:
            loss, dup, reo = self.loss, self.duplicate, self.reorder
            r = self.rng.random()
            copies = 0 if r < loss else (2 if self.rng.random() < dup else 1)
            delay = self.rng.uniform(0.005, 0.05) if self.rng.random() < reo else 0.0
        for _ in range(copies):
            if delay:
                threading.Timer(delay, send, args=(data,)).start()
            else:
                send(data)

    def _from_vehicle(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.vehicle.recv_msg()
            except Exception:
                msg = None
            if msg is None:
                time.sleep(0.001)
                continue
            if msg.get_type() == "BAD_DATA":
                continue
            frame = bytes(msg.get_msgbuf())
            clean_sock, clean_addrs = self.sides["clean"]
            for a in list(clean_addrs or ()):        # every ground station on the clean port
                try:
                    clean_sock.sendto(frame, a)
                except OSError:
                    pass                             # one that has gone away
            sock, addr = self.sides["faulty"]
            if addr is not None:
                self._faulty(frame, lambda d, s=sock, a=addr: s.sendto(d, a))

    def _from_ground(self) -> None:
        import select
        socks = [self.sides["faulty"][0], self.sides["clean"][0]]
        while not self._stop.is_set():
            ready, _, _ = select.select(socks, [], [], 0.05)
            for s in ready:
                try:
                    data, addr = s.recvfrom(65536)
                except OSError:
                    continue
                name = "faulty" if s is socks[0] else "clean"
                if name == "clean":
                    self.sides["clean"][1] = (self.sides["clean"][1] or set()) | {addr}
                    self._to_vehicle(data)
                else:
                    self.sides["faulty"][1] = addr
                    # MAVLink 2 frame: msgid in bytes 7..9; 73 MISSION_ITEM_INT, 39 MISSION_ITEM
                    if len(data) > 10 and data[0] == 0xFD and int.from_bytes(data[7:10], "little") in (39, 73):
                        self.items_seen += 1
                    self._faulty(data, self._to_vehicle)

    def _to_vehicle(self, data: bytes) -> None:
        try:
            self.vehicle.write(data)
        except OSError:
            pass

    def close(self) -> None:
        self._stop.set()
        for th in self._threads:
            th.join(2)
        for s, _ in self.sides.values():
            s.close()
        self.vehicle.close()


def run_connect_trials(urls: list[str], trials: list[Trial], out=sys.stdout) -> list[TrialResult]:
    """Trials against user-run vehicles (one per URL), through FaultRelays."""
    from convoy_mav.link.backends import PymavlinkBackend
    from convoy_mav.link.protocol import MissionClient
    from convoy_mav.link.upload import upload_fleet

    rng = random.Random(12345)
    relays = [FaultRelay(u, rng) for u in urls]
    results = []
    links = []
    try:
        from convoy_mav.link.connection import Link
        links = [Link(f"udpout:127.0.0.1:{r.clean_port}", sysid=254) for r in relays]
        infos = []
        for link in links:
            found = link.wait_vehicles(count=1, timeout_s=30)
            if not found:
                raise ConvoyMavError(f"--connect {link.endpoint.url}: no vehicle heard within 30 s")
            sid, info = sorted(found.items())[0]
            infos.append(info)
        autopilot = "ardupilot" if infos[0].autopilot == 3 else "px4"
        readers = [MissionClient(link, info.sysid, info.compid, window=8 if autopilot == "ardupilot" else 1)
                   for link, info in zip(links, infos)]
        home = None
        with PymavlinkBackend([f"udpout:127.0.0.1:{relays[0].clean_port}"]) as be:
            # a vehicle just started has no home (no GPS fix) for a while: wait for it
            v0 = be.vehicles([infos[0].sysid], timeout_s=10)[infos[0].sysid]
            deadline = time.monotonic() + 90
            while home is None and time.monotonic() < deadline:
                home = v0.home(timeout_s=2)
        if home is None:
            raise ConvoyMavError(f"--connect {urls[0]}: no HOME_POSITION within 90 s")
        home = (home[0], home[1], home[2])
        for t in trials:
            t = Trial(**{**t.__dict__, "vehicles": len(relays), "autopilot": autopilot, "shared": False,
                         "old_items": t.old_items[:1] * len(relays), "new_items": t.new_items[:1] * len(relays)})
            res = TrialResult(t)
            base = 10 * t.index % 100
            olds = [mission(autopilot, t.old_items[i], base + 2 * i, home) for i in range(len(relays))]
            news = [mission(autopilot, t.new_items[i], base + 2 * i + 1, home) for i in range(len(relays))]
            try:
                for r, c, old in zip(relays, readers, olds):
                    r.set_faults(0.0, 0.0, 0.0)
                    for tries in range(20):        # NO_SPACE just after boot, a transfer still open
                        try:
                            c.upload(old)
                            if same_mission(old, c.download(), autopilot) is None:
                                break
                        except ConvoyMavError:
                            if tries == 19:
                                raise
                        time.sleep(1.0)
                    else:
                        raise ConvoyMavError("could not put the old mission on (clean link)")
            except ConvoyMavError as exc:
                res.errors.append(f"setup: {exc}")
                res.outcomes = ["setup-failed"] * len(relays)
                results.append(res)
                continue
            with tempfile.TemporaryDirectory(prefix="convoy-mav-soak-") as tmp:
                plan = write_plan(Path(tmp) / "plan", autopilot, [i.sysid for i in infos], news, home)
                for r in relays:
                    r.set_faults(t.loss, t.duplicate, t.reorder)
                stop = threading.Event()

                def saboteur():
                    while not stop.is_set():
                        if relays[0].items_seen >= t.event_at_item:
                            relays[0].cut(t.drop_s)
                            return
                        stop.wait(0.002)

                sab = threading.Thread(target=saboteur, daemon=True, name="soak saboteur")
                if t.event == "drop":
                    sab.start()
                t0 = time.monotonic()
                rep, exc, hung = _upload_in_thread(lambda: upload_fleet(
                    plan, [f"udpout:127.0.0.1:{r.faulty_port}" for r in relays],
                    progress=False, discover_timeout_s=15, home_timeout_s=30, out=io.StringIO()))
                stop.set()
                res.seconds = time.monotonic() - t0
                for r in relays:
                    r.set_faults(0.0, 0.0, 0.0)
                    r.cut_until = 0.0
                time.sleep(1.0 if t.event == "drop" else 0.0)
                statuses, reasons, res.errors = _statuses(rep, exc, hung, len(relays))
                for i, c in enumerate(readers):
                    try:
                        holds = c.download()
                    except ConvoyMavError:
                        time.sleep(9.0)       # an ArduPilot still in a dropped transfer gives up after 8 s
                        try:
                            holds = c.download()
                        except ConvoyMavError:
                            holds = None
                    others = [m for j, m in enumerate(olds + news) if j not in (i, len(relays) + i)]
                    res.outcomes.append(judge(autopilot, statuses[i], reasons[i], holds, olds[i], news[i], others))
            results.append(res)
            print(_progress_line(res), file=sys.stderr, flush=True)
    finally:
        for link in links:
            link.close()
        for r in relays:
            r.close()
    return results


# -- table --------------------------------------------------------------------------------------
def _progress_line(r: TrialResult) -> str:
    t = r.trial
    return (f"  trial {t.index:4d} {t.kind:<28} loss {t.loss:4.0%} dup {t.duplicate:4.0%} reo {t.reorder:4.0%} "
            f"{r.seconds:6.1f} s  {' '.join(r.outcomes)}"
            + (f"  [{r.errors[0][:90]}]" if r.errors and any(o not in ("verified",) for o in r.outcomes) else ""))


def table(results: list[TrialResult], title: str,
          setup: str = "vehicles per trial 1-3, on separate links or one shared link") -> str:
    cols = list(OUTCOMES)
    extra = sorted({o for r in results for o in r.outcomes} - set(cols))
    cols += extra
    groups: dict[str, Counter] = defaultdict(Counter)
    trials: Counter = Counter()
    for r in results:
        trials[r.trial.kind] += 1
        for o in r.outcomes:
            groups[r.trial.kind][o] += 1
    lines = [title, ""]
    head = f"| {'autopilot  link     event':<28} | trials | " + " | ".join(f"{c:>8}" for c in cols) + " |"
    lines += [head, "|" + "|".join("-" * (len(p)) for p in head.split("|")[1:-1]) + "|"]
    tot: Counter = Counter()
    for kind in sorted(groups):
        lines.append(f"| {kind:<28} | {trials[kind]:>6} | " + " | ".join(f"{groups[kind][c]:>8}" for c in cols) + " |")
        tot.update(groups[kind])
    lines.append(f"| {'all':<28} | {len(results):>6} | " + " | ".join(f"{tot[c]:>8}" for c in cols) + " |")
    secs = [r.seconds for r in results]
    if secs:
        lines += ["", f"per trial: median {statistics.median(secs):.1f} s, longest {max(secs):.1f} s "
                  f"(hang bound {HANG_S:g} s); loss 0-50 % each way, duplication and reordering 0-20 % in about "
                  f"half the trials; {setup}"]
    bad = tot["mixed"] + tot["misdelivered"] + tot["hang"]
    lines.append(f"target 0 mixed, 0 misdelivered, 0 hangs: {'met' if bad == 0 else 'MISSED'}")
    return "\n".join(lines)


def _run_one(args: tuple[int, int]) -> TrialResult:
    index, seed = args
    rng = random.Random(seed * 1_000_003 + index)
    t = make_trial(index, rng)
    try:
        return run_fake_trial(t)
    except Exception as exc:                     # a crash of the harness is reported, not hidden
        r = TrialResult(t, ["mixed"] * t.vehicles, 0.0, [f"soak harness: {type(exc).__name__}: {exc}"])
        return r


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m convoy_mav.link.soak", description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=1000, help="number of randomized trials (default 1000)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the trial generator (default 1)")
    ap.add_argument("--jobs", type=int, default=2, help="trials run at once, one process each (default 2)")
    ap.add_argument("--connect", action="append", default=[], metavar="URL",
                    help="soak vehicles you run (one URL per vehicle, e.g. tcp:127.0.0.1:5760) instead of "
                         "fake ones; link loss, duplication, reordering and drops are injected by a relay")
    ap.add_argument("--quiet", action="store_true", help="no per-trial progress lines on stderr")
    args = ap.parse_args(argv)
    if args.trials < 1:
        ap.error(f"--trials {args.trials}: expected 1 or more")
    if args.jobs < 1:
        ap.error(f"--jobs {args.jobs}: expected 1 or more")
    t0 = time.monotonic()
    if args.connect:
        rng = random.Random(args.seed)
        trials = [make_trial(i, rng, allow_reboot=False) for i in range(args.trials)]
        results = run_connect_trials(args.connect, trials)
        title = (f"upload soak against {len(args.connect)} user-run vehicle(s) ({', '.join(args.connect)}), "
                 f"{len(results)} trials, seed {args.seed}")
    else:
        work = [(i, args.seed) for i in range(args.trials)]
        results = []
        if args.jobs == 1:
            for w in work:
                results.append(_run_one(w))
                if not args.quiet:
                    print(_progress_line(results[-1]), file=sys.stderr, flush=True)
        else:
            import multiprocessing as mp
            with mp.get_context("spawn").Pool(args.jobs, maxtasksperchild=50) as pool:
                for r in pool.imap_unordered(_run_one, work):
                    results.append(r)
                    if not args.quiet:
                        print(_progress_line(r), file=sys.stderr, flush=True)
        results.sort(key=lambda r: r.trial.index)
        title = (f"upload soak on fake vehicles, {len(results)} trials, seed {args.seed}, "
                 f"{args.jobs} at a time ({os.cpu_count()} CPUs)")
    print(table(results, title, "one trial at a time on the vehicles given" if args.connect
                else "vehicles per trial 1-3, on separate links or one shared link"))
    print(f"({time.monotonic() - t0:.0f} s wall)")
    bad = [r for r in results if any(o in ("mixed", "misdelivered", "hang") for o in r.outcomes)]
    for r in bad[:20]:
        print("  " + _progress_line(r).strip() + ("  " + "; ".join(r.errors)[:300] if r.errors else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
