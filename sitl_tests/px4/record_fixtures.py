"""Record the PX4 fixtures in sitl_tests/data/px4 from PX4's own SITL (see its README.md).

Run inside a private network namespace, with PX4_SITL_DIR naming the built tree:

    PX4_SITL_DIR=/work/lab/px4/build/px4_sitl_default unshare -n bash -c \
        'ip link set lo up && exec python sitl_tests/px4/record_fixtures.py --out sitl_tests/data/px4'

Two fresh SIH fixed-wing instances (sysid 1 and 2), ground side over udpin:127.0.0.1:14550 with
convoy-mav's own MAVLink client (the uploads and downloads are real exchanges with PX4):
  params.json       the mission-relevant parameters as PX4 reports them (PARAM_REQUEST_READ)
  storage.json      a probe mission: every field sent, and the mission PX4 hands back
  feasibility.json  a take-off + unlimited loiter without landing: PX4's STATUSTEXTs after the
                    upload, and its COMMAND_ACK and STATUSTEXTs for MAV_CMD_MISSION_START
  loiter_cw.tlog / loiter_ccw.tlog  take-off, then LOITER_UNLIM +150 m / -150 m (with the landing
                    PX4 requires, never reached), GLOBAL_POSITION_INT at 5 Hz plus HEARTBEAT,
                    MISSION_CURRENT, VFR_HUD and STATUSTEXT, for FLY_S seconds after the start
  loiter.json       the flown missions (as read back) and where each circle is
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from px4_sitl import GCS_URL, HOME_LAT_DEG, HOME_LON_DEG, Px4Fleet, build_dir, build_problem, private_netns_problem  # noqa: E402

from convoy_mav import geo  # noqa: E402
from convoy_mav.formats.tlog import TlogWriter  # noqa: E402
from convoy_mav.link.connection import Link  # noqa: E402
from convoy_mav.link.errors import CommandError  # noqa: E402
from convoy_mav.link.protocol import MissionClient  # noqa: E402
from convoy_mav.missions.items import MissionItem, deg_to_e7  # noqa: E402

NAN = float("nan")
FLY_S = 330.0                   # seconds recorded after MISSION_START (about four laps)
LOITER_ALT_M = 60.0
PARAMS = ("MIS_TKO_LAND_REQ", "FW_LND_ANG", "NAV_LOITER_RAD", "NAV_ACC_RAD", "FW_AIRSPD_TRIM",
          "FW_AIRSPD_MIN", "FW_AIRSPD_MAX", "FW_R_LIM", "MIS_TAKEOFF_ALT", "NPFG_PERIOD", "NPFG_DAMPING",
          "RTL_RETURN_ALT", "MAV_SYS_ID")
KEEP = {"HEARTBEAT", "MISSION_CURRENT", "VFR_HUD", "STATUSTEXT", "MISSION_ITEM_REACHED",
        "HOME_POSITION", "COMMAND_ACK", "EXTENDED_SYS_STATE"}
POS_PERIOD_MS = 200             # GLOBAL_POSITION_INT kept every 200 ms of vehicle time


def _e7(e_m: float, n_m: float) -> tuple[int, int]:
    lat, lon, _ = geo.enu2geodetic(e_m, n_m, 0.0, HOME_LAT_DEG, HOME_LON_DEG, 0.0)
    return deg_to_e7(lat), deg_to_e7(lon)


def _item(seq: int, command: int, frame: int = 6, **kw) -> MissionItem:
    return MissionItem(seq=seq, command=command, frame=frame, current=1 if seq == 0 else 0, **kw)


def _landing(seq: int) -> list[MissionItem]:
    """Approach 430 m south of home at 30 m, land at home (glide 4.0 deg < FW_LND_ANG 5)."""
    ax, ay = _e7(0.0, -430.0)
    hx, hy = _e7(0.0, 0.0)
    return [_item(seq, 16, param4=NAN, x=ax, y=ay, z=30.0), _item(seq + 1, 21, param4=NAN, x=hx, y=hy, z=0.0)]


def probe_mission() -> list[MissionItem]:
    """Every parameter set to something recognisable, to see what PX4 keeps."""
    tx, ty = _e7(0.0, 300.0)
    wx, wy = _e7(300.0, 600.0)
    lx, ly = _e7(-300.0, 600.0)
    cx, cy = _e7(0.0, 900.0)
    items = [
        _item(0, 22, param1=15.0, param2=2.0, param3=3.0, param4=NAN, x=tx, y=ty, z=60.0),
        _item(1, 178, frame=2, param1=0.0, param2=15.5, param3=-1.0, param4=0.0),
        _item(2, 16, param1=1.5, param2=12.0, param3=25.0, param4=-90.0, x=wx, y=wy, z=70.0),
        _item(3, 19, param1=42.5, param2=1.0, param3=-77.25, param4=1.0, x=lx, y=ly, z=80.0),
        _item(4, 19, param1=10.0, param2=0.0, param3=90.0, param4=0.0, x=lx, y=ly, z=80.0),
        _item(5, 31, param1=1.0, param2=-95.5, param3=7.0, param4=1.0, x=cx, y=cy, z=90.0),
        _item(6, 17, param1=5.0, param2=6.0, param3=150.5, param4=45.0, x=cx, y=cy, z=90.0),
        _item(7, 17, param3=-120.0, param4=NAN, x=cx, y=cy, z=90.0),
    ]
    return items + _landing(len(items))


def no_landing_mission() -> list[MissionItem]:
    """What convoy-mav sent before issue 11: take-off (pitch 15) and an unlimited loiter."""
    tx, ty = _e7(0.0, 300.0)
    cx, cy = _e7(0.0, 700.0)
    return [_item(0, 22, param1=15.0, param4=NAN, x=tx, y=ty, z=LOITER_ALT_M),
            _item(1, 17, param3=150.0, param4=NAN, x=cx, y=cy, z=LOITER_ALT_M)]


def loiter_mission(radius_p3: float, centre_en: tuple[float, float]) -> list[MissionItem]:
    tx, ty = _e7(0.0, 300.0)
    cx, cy = _e7(*centre_en)
    items = [_item(0, 22, param4=NAN, x=tx, y=ty, z=LOITER_ALT_M),
             _item(1, 17, param3=radius_p3, param4=NAN, x=cx, y=cy, z=LOITER_ALT_M)]
    return items + _landing(len(items))


def _jsonable(it: MissionItem) -> dict:
    d = dict(it.__dict__)
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}


class Texts:
    """STATUSTEXTs per sysid with their arrival time (chunks joined by the Link)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.by_sysid: dict[int, list[tuple[float, int, str]]] = {}
        self.events: dict[int, list[tuple[float, str]]] = {}

    def event_ids(self, sysid: int, t: float) -> list[str]:
        with self.lock:
            return [e for (tt, e) in self.events.get(sysid, []) if tt >= t]

    def __call__(self, msg) -> None:
        if msg.get_type() == "UNKNOWN_410":          # EVENT: keep its raw id (pymavlink cannot decode)
            buf = bytes(msg.data)
            if len(buf) > 14 and buf[0] == 0xFD:
                import struct
                eid = struct.unpack("<I", (buf[10:14]))[0]
                with self.lock:
                    self.events.setdefault(buf[5], []).append((time.monotonic(), f"0x{eid:08x}"))
            return
        if msg.get_type() == "STATUSTEXT":
            with self.lock:
                self.by_sysid.setdefault(msg.get_srcSystem(), []).append(
                    (time.monotonic(), msg.severity, msg.text, getattr(msg, "id", 0),
                     getattr(msg, "chunk_seq", 0)))

    def since(self, sysid: int, t: float) -> list[dict]:
        with self.lock:
            return [{"severity": s, "text": x, "id": i, "chunk_seq": k}
                    for (tt, s, x, i, k) in self.by_sysid.get(sysid, []) if tt >= t]


class Recorder:
    """Trimmed tlog of one sysid: GLOBAL_POSITION_INT every POS_PERIOD_MS, plus KEEP types."""

    def __init__(self, path: Path, sysid: int):
        self.w = TlogWriter(path)
        self.sysid = sysid
        self.on = False
        self.last_pos_ms = -10**9
        self.lock = threading.Lock()

    def __call__(self, msg) -> None:
        if not self.on or msg.get_srcSystem() != self.sysid:
            return
        t = msg.get_type()
        if t == "GLOBAL_POSITION_INT":
            if msg.time_boot_ms - self.last_pos_ms < POS_PERIOD_MS:
                return
            self.last_pos_ms = msg.time_boot_ms
        elif t not in KEEP:
            return
        with self.lock:
            self.w.write(msg.get_msgbuf(), int(time.time() * 1e6))

    def close(self):
        with self.lock:
            self.on = False
            self.w.close()


def read_params(client: MissionClient, link: Link, sysid: int) -> dict[str, float]:
    out = {}
    with link.subscribe(sysid, None, ("PARAM_VALUE",)) as inbox:
        for name in PARAMS:
            for _ in range(5):
                link.send(lambda mav, n=name: mav.param_request_read_send(sysid, 1, n.encode(), -1))
                deadline = time.monotonic() + 1.0
                got = None
                while time.monotonic() < deadline:
                    m = inbox.get(deadline - time.monotonic())
                    if m is not None and m.param_id == name:
                        got = m
                        break
                if got is not None:
                    v = got.param_value
                    if got.param_type in (1, 2, 3, 4, 5, 6):   # integer params travel as bytes
                        import struct
                        v = struct.unpack("<i", struct.pack("<f", v))[0]
                    out[name] = v
                    break
    return out


def wait_ready(link: Link, sysid: int, timeout_s: float = 90.0) -> None:
    """HOME_POSITION heard and the estimator settled (PX4 refuses to arm before)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if link.latest(sysid, "HOME_POSITION") is not None and link.latest(sysid, "GLOBAL_POSITION_INT"):
            return
        link.send(lambda mav: mav.command_long_send(sysid, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0))
        time.sleep(1.0)
    raise RuntimeError(f"sysid {sysid}: no HOME_POSITION within {timeout_s:g} s")


def arm_and_start(client: MissionClient, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            client.command(400, (1,), "arm")
            break
        except CommandError:
            if time.monotonic() > deadline:
                raise
            time.sleep(2.0)
    client.command(300, (0, 0), "MAV_CMD_MISSION_START")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/convoy-mav-px4-record"))
    ap.add_argument("--fly-s", type=float, default=FLY_S)
    ap.add_argument("--only", choices=("feasibility",), help="stop after the feasibility record")
    args = ap.parse_args(argv)
    for why in (build_problem(), private_netns_problem()):
        if why:
            print(f"record_fixtures: {why}", file=sys.stderr)
            return 2
    subprocess.run(["rm", "-rf", str(args.workdir)], check=False)
    args.out.mkdir(parents=True, exist_ok=True)
    texts = Texts()
    recs = {1: Recorder(args.out / "loiter_cw.tlog", 1), 2: Recorder(args.out / "loiter_ccw.tlog", 2)}

    def on_message(msg):
        texts(msg)
        for r in recs.values():
            r(msg)

    with Px4Fleet(build_dir(), 2, args.workdir) as fleet, Link(GCS_URL, on_message=on_message) as link:
        link.wait_vehicles(sysids=(1, 2), timeout_s=60.0)
        c1, c2 = MissionClient(link, 1), MissionClient(link, 2)
        for s in (1, 2):
            wait_ready(link, s)
        params = read_params(c1, link, 1)
        (args.out / "params.json").write_text(json.dumps(params, indent=1, sort_keys=True) + "\n")
        print("params", params, flush=True)

        # storage probe (sysid 1)
        sent = probe_mission()
        c1.upload(sent)
        got = c1.download()
        (args.out / "storage.json").write_text(json.dumps(
            {"sent": [_jsonable(i) for i in sent], "got": [_jsonable(i) for i in got]}, indent=1) + "\n")
        print("storage: sent", len(sent), "got", len(got), flush=True)

        # feasibility (sysid 1): no landing
        bad = no_landing_mission()
        t = t_upload = time.monotonic()
        c1.upload(bad)
        time.sleep(3.0)
        after_upload = texts.since(1, t)
        words_after_upload = link.words(1, t, max_severity=7)      # STATUSTEXT and decoded EVENTs
        mc = link.latest(1, "MISSION_CURRENT")
        mission_current = {k: getattr(mc, k, None) for k in ("seq", "total", "mission_state", "mission_mode")}
        held = c1.download()
        t = time.monotonic()
        try:
            c1.command(300, (0, 0), "MAV_CMD_MISSION_START", retries=0)
            start_result = 0
        except CommandError as exc:
            start_result = exc.result
        time.sleep(2.0)
        (args.out / "feasibility.json").write_text(json.dumps(
            {"params": {k: params.get(k) for k in ("MIS_TKO_LAND_REQ", "FW_LND_ANG")},
             "sent": [_jsonable(i) for i in bad], "held": [_jsonable(i) for i in held],
             "statustext_after_upload": after_upload, "vehicle_words_after_upload": words_after_upload,
             "event_ids_after_upload": texts.event_ids(1, t_upload),
             "mission_current_after_upload": mission_current, "mission_start_result": start_result,
             "event_ids_after_start": texts.event_ids(1, t),
             "statustext_after_start": texts.since(1, t),
             "vehicle_words_after_start": link.words(1, t, max_severity=7)}, indent=1) + "\n")
        if args.only == "feasibility":
            return 0
        print("feasibility:", after_upload, start_result, flush=True)

        # loiters: +150 (sysid 1) and -150 (sysid 2), centres 700 m north and 700 m east
        flights = {1: loiter_mission(150.0, (0.0, 700.0)), 2: loiter_mission(-150.0, (700.0, 0.0))}
        for s, c in ((1, c1), (2, c2)):
            c.upload(flights[s])
        back = {s: c.download() for s, c in ((1, c1), (2, c2))}
        for r in recs.values():
            r.on = True
        t_start = time.monotonic()
        for c in (c1, c2):
            arm_and_start(c)
        while time.monotonic() - t_start < args.fly_s:
            time.sleep(1.0)
        for r in recs.values():
            r.close()
        (args.out / "loiter.json").write_text(json.dumps(
            {"home": [HOME_LAT_DEG, HOME_LON_DEG],
             "flights": {str(s): {"tlog": recs[s].w.path.name, "radius_p3": flights[s][1].param3,
                                  "centre_lat_deg": flights[s][1].x / 1e7, "centre_lon_deg": flights[s][1].y / 1e7,
                                  "alt_m": LOITER_ALT_M, "mission_read_back": [_jsonable(i) for i in back[s]]}
                         for s in (1, 2)},
             "fly_s": args.fly_s, "statustexts": {str(s): texts.since(s, t_start) for s in (1, 2)}},
            indent=1) + "\n")
        print(fleet.log_tail(0, 10))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
