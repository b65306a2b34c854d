"""`convoy-mav land` on fake vehicles over loopback MAVLink: the watch ends, every aircraft comes home.

- The bundled default (6 ArduPlanes) flown onto its circle, then landed 30 s apart: every one
  touches down near its launch point and disarms, each leaves its circle at least the interval
  after the one before, and no two airborne aircraft come closer than the plan's separation
  (horizontal >= min_separation_m or vertical >= min_vertical_separation_m), all measured from
  the telemetry the ground received, not from the land report.
- One vehicle whose mission has no DO_LAND_START refuses (ArduPlane: FAILED): the CLI names it
  and exits 1, the other lands.
- Bad input: one line, exit 2.
"""

from __future__ import annotations

import io
import json
import math
import subprocess
import sys
import threading
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from convoy_mav.cli import main
from convoy_mav.control.fleet import start_fleet
from convoy_mav.control.land import land_fleet
from convoy_mav.geo import geodetic2enu
from convoy_mav.link.upload import upload_fleet
from convoy_mav.sim.fleet import Fleet

MISSIONS = Path(__file__).resolve().parents[2] / "missions"
SPEEDUP = 25.0
TOUCHDOWN_M = 15.0           # touchdown within this of the aircraft's launch point (NAV_LAND); measured 0.3-4.2 m
INTERVAL_S = 30.0


class _Recorder:
    """Every GLOBAL_POSITION_INT and HEARTBEAT the ground receives: (sysid, boot s, ...)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.pos: dict[int, list[tuple[float, float, float, float]]] = {}
        self.armed: dict[int, bool] = {}

    def __call__(self, msg) -> None:
        t = msg.get_type()
        with self.lock:
            if t == "GLOBAL_POSITION_INT":
                self.pos.setdefault(msg.get_srcSystem(), []).append(
                    (msg.time_boot_ms / 1000.0, msg.lat / 1e7, msg.lon / 1e7, msg.relative_alt / 1000.0,
                     msg.vy / 100.0, msg.vx / 100.0, msg.vz / 100.0))
            elif t == "HEARTBEAT" and msg.type != 6:
                self.armed[msg.get_srcSystem()] = bool(msg.base_mode & 128)


def _plan(tmp_path: Path, count: int) -> Path:
    sc = tmp_path / "sc.toml"
    sc.write_text((MISSIONS / "default.toml").read_text().replace("count = 6", f"count = {count}"))
    plan_dir = tmp_path / "plan"
    assert main(["plan", str(sc), "--out", str(plan_dir)]) == 0
    return plan_dir


def _fly_to_circles(plan_dir: Path, fleet: Fleet, rec=None) -> dict:
    plan = json.loads((plan_dir / "plan.json").read_text())
    up = upload_fleet(plan_dir, fleet.endpoints, progress=False, out=io.StringIO(), check_params=False)
    assert up.ok, up.table()
    joined = max(r["join_s"] for r in plan["schedule"]) + 0.5 * float(plan["lap_s"])
    start_fleet(plan_dir, fleet.endpoints, duration_s=joined, keep_phase=False, correct_circle=False,
                out=io.StringIO(), position_rate_hz=5 * SPEEDUP, on_message=rec)
    return plan


@pytest.mark.timeout(300)
def test_land_brings_all_six_home_one_at_a_time_apart(tmp_path):
    plan_dir = _plan(tmp_path, 6)
    plan = json.loads((plan_dir / "plan.json").read_text())
    acs = plan["aircraft"]
    rec = _Recorder()
    with Fleet(count=6, speedup=SPEEDUP, home=(plan["launch_lat_deg"], plan["launch_lon_deg"],
                                               plan["launch_alt_amsl_m"]),
               airspeed_mps=float(acs[0]["airspeed_mps"]),
               headings_deg=[float(a["takeoff_heading_deg"]) for a in acs]) as fleet:
        _fly_to_circles(plan_dir, fleet)
        out = io.StringIO()
        rep = land_fleet(plan_dir, fleet.endpoints, interval_s=INTERVAL_S, on_message=rec, out=out,
                         position_rate_hz=5 * SPEEDUP)
    text = out.getvalue()
    assert not rep.failed, text
    # one status line per aircraft, each landed and disarmed
    for a in acs:
        assert sum(1 for line in text.splitlines() if line.startswith(f"{a['name']} (sysid {a['sysid']}): landed and disarmed")) == 1

    # from the telemetry: on the ground and disarmed at the end, where, when it left its circle
    lat0, lon0 = plan["launch_lat_deg"], plan["launch_lon_deg"]
    tracks, tracks_v = {}, {}
    for a in acs:
        sid = a["sysid"]
        arr = np.array(rec.pos[sid])
        arr = arr[np.argsort(arr[:, 0])]
        e, n = np.array([geodetic2enu(la, lo, 0.0, lat0, lon0, 0.0)[:2] for la, lo in arr[:, 1:3]]).T
        tracks[sid] = (arr[:, 0], e, n, arr[:, 3])
        tracks_v[sid] = arr[:, 4:7]             # east, north, sink m/s
        assert rec.armed[sid] is False, f"{a['name']} still armed"
        assert arr[-1, 3] < 1.0, f"{a['name']} not on the ground: {arr[-1, 3]:.1f} m"
    touchdown, left = {}, {}
    for a in acs:
        t, e, n, h = tracks[a["sysid"]]
        k = int(np.argmax(h < 0.5))
        # the last sample above 0.5 m carried down its glide to 0 m (its velocity): on a loaded
        # machine samples can be seconds apart, the next one far along the roll-out
        ve, vn, vz = tracks_v[a["sysid"]][k - 1]
        dt = min(h[k - 1] / vz, t[k] - t[k - 1]) if vz > 0.1 else 0.0
        touchdown[a["name"]] = math.hypot(e[k - 1] + ve * dt, n[k - 1] + vn * dt)
        ce, cn, _ = geodetic2enu(a["center_lat_deg"], a["center_lon_deg"], 0.0, lat0, lon0, 0.0)
        d = np.hypot(e - ce, n - cn)
        r = float(a["radius_m"])
        on = np.nonzero(d < r + 30.0)[0]
        left[a["name"]] = t[on[-1]]
    print("touchdown from launch m:", {k: round(v, 1) for k, v in touchdown.items()})
    assert max(touchdown.values()) <= TOUCHDOWN_M, touchdown
    order = [a["name"] for a in acs]
    gaps = [left[b] - left[a] for a, b in zip(order, order[1:])]
    print("left the circle, s apart:", [round(g, 1) for g in gaps])
    assert min(gaps) >= INTERVAL_S - 2.0, gaps

    # closest approach between airborne aircraft during the landing, interpolated on one clock
    t_from = min(left.values()) - 5.0
    t_to = max(tr[0][-1] for tr in tracks.values())
    grid = np.arange(t_from, t_to, 0.1)
    pos = {}
    for sid, (t, e, n, h) in tracks.items():
        pos[sid] = (np.interp(grid, t, e), np.interp(grid, t, n), np.interp(grid, t, h))
    min_h = float(plan["scenario"]["plan"]["min_separation_m"])
    min_v = float(plan.get("scenario", {}).get("plan", {}).get("min_vertical_separation_m") or 30.0)
    closest, worst = math.inf, None
    sids = sorted(pos)
    for i, a in enumerate(sids):
        for b in sids[i + 1:]:
            ea, na, ha = pos[a]
            eb, nb, hb = pos[b]
            air = (ha > 2.0) & (hb > 2.0)
            dh = np.hypot(ea - eb, na - nb)
            dv = np.abs(ha - hb)
            d3 = np.hypot(dh, dv)
            if air.any():
                k = int(np.argmin(np.where(air, d3, np.inf)))
                if d3[k] < closest:
                    closest, worst = float(d3[k]), (a, b, float(grid[k] - t_from), float(dh[k]), float(dv[k]))
                assert not np.any(air & (dh < min_h) & (dv < min_v)), \
                    f"sysid {a} and {b} closer than {min_h:g} m and {min_v:g} m"
    print(f"closest approach between airborne aircraft: {closest:.1f} m (sysid {worst[0]}-{worst[1]}, "
          f"{worst[3]:.1f} m horizontally, {worst[4]:.1f} m vertically, {worst[2]:.0f} s in)")
    assert rep.closest_m is not None and abs(rep.closest_m - closest) < 15.0


@pytest.mark.timeout(240)
def test_a_vehicle_that_refuses_the_landing_is_named(tmp_path, capsys):
    plan_dir = _plan(tmp_path, 2)
    plan = json.loads((plan_dir / "plan.json").read_text())
    acs = plan["aircraft"]
    with Fleet(count=2, speedup=SPEEDUP, home=(plan["launch_lat_deg"], plan["launch_lon_deg"],
                                               plan["launch_alt_amsl_m"]),
               airspeed_mps=float(acs[0]["airspeed_mps"]),
               headings_deg=[float(a["takeoff_heading_deg"]) for a in acs]) as fleet:
        _fly_to_circles(plan_dir, fleet)
        # uav2's mission loses its DO_LAND_START (a DO_CHANGE_SPEED in its place, same count)
        v = fleet.vehicles[1]
        items = v.mission
        k = next(i for i, it in enumerate(items) if it.command == 189)
        items[k] = replace(items[k], command=178, param1=0.0, param2=22.0, param3=-1.0)
        v.load_mission(items)
        capsys.readouterr()
        rc = main(["land", str(plan_dir), *sum((["--connect", e] for e in fleet.endpoints), []),
                   "--interval", "5"])
    text = capsys.readouterr().out
    assert rc == 1, text
    assert "uav1 (sysid 1): landed and disarmed" in text
    assert "uav2 (sysid 2): NOT landed: refused the landing" in text and "FAILED" in text
    assert "convoy-mav land: error: not landed: uav2 (sysid 2)" in text


@pytest.mark.parametrize("args, says", [
    (["land", "/nonexistent/plan", "--connect", "udpout:127.0.0.1:9"], "not a directory"),
    (["land", "{plan}", "--dry-run", "--only", "uav9"], "--only uav9: not an aircraft of the plan"),
    (["land", "{plan}", "--interval", "-3", "--dry-run"], "--interval -3: expected >= 0"),
    (["land", "{plan}"], "--connect: missing"),
])
def test_bad_input_is_one_line_exit_2(args, says):
    plan = str(MISSIONS / "examples" / "default")
    p = subprocess.run([sys.executable, "-m", "convoy_mav", *[a.replace("{plan}", plan) for a in args]],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0] and "Traceback" not in p.stderr, p.stderr
