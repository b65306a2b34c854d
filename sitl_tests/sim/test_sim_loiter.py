"""A fake vehicle flies NAV_LOITER_UNLIM, measured the way a ground station sees it: from its
GLOBAL_POSITION_INT stream over loopback UDP, after a real upload, arm and MISSION_START.

References: PX4 holds the commanded radius (within 3 %). ArduPlane does not: the same ArduPlane
SITL build at the same field (shared/data/arduplane/README.md, facts sheet) flew 150 -> 167 m and
200 -> 218 m when armed after its GPS had given the barometer the field elevation, which is the
realistic order here (the ground station arms a minute of simulated time after boot); the fake
ArduPlane must match those within 1.5 %. (The logs, armed before that, flew 158.1 and 207.0 m;
sitl_tests/sim_air checks those.)
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from sim_helpers import CMAC, Gcs

from convoy_mav import geo
from convoy_mav.sim.fleet import Fleet

SPEEDUP = 60.0
FLIGHT_S = 480.0            # simulated
MEASURE_LAST_S = 180.0      # simulated; about four laps


def _mission(autopilot: str, radius_p3: float) -> tuple[list[dict], tuple[float, float]]:
    lat0, lon0, alt0 = CMAC
    clat, clon, _ = geo.enu2geodetic(0.0, 700.0, 0.0, lat0, lon0, alt0)   # 700 m north, as the logs
    cx, cy = int(round(clat * 1e7)), int(round(clon * 1e7))
    items = [dict(command=16, frame=0, x=int(round(lat0 * 1e7)), y=int(round(lon0 * 1e7)), z=0.0)] \
        if autopilot == "ardupilot" else []
    items.append(dict(command=22, frame=6, param1=10.0, z=60.0,
                      x=cx if autopilot == "px4" else 0, y=cy if autopilot == "px4" else 0))
    items.append(dict(command=17, frame=6, param3=radius_p3, x=cx, y=cy, z=100.0))
    if autopilot == "px4":
        # PX4's feasibility check (fixed-wing MIS_TKO_LAND_REQ = 2) wants a landing, never reached
        alat, alon, _ = geo.enu2geodetic(0.0, -430.0, 0.0, lat0, lon0, alt0)
        items.append(dict(command=16, frame=6, x=int(round(alat * 1e7)), y=int(round(alon * 1e7)), z=30.0))
        items.append(dict(command=21, frame=6, x=int(round(lat0 * 1e7)), y=int(round(lon0 * 1e7)), z=0.0))
    return items, (float(clat), float(clon))


class _Flight:
    def __init__(self, autopilot: str, radius_p3: float, wind_mps: float):
        self.fleet = Fleet(count=1, autopilot=autopilot, speedup=SPEEDUP, wind=(wind_mps, 270.0))
        self.items, self.centre = _mission(autopilot, radius_p3)
        self.samples: list[tuple[float, float, float]] = []     # (t_s, east_m, north_m)

    def start(self):
        self.fleet.start()
        self.gcs = Gcs(self.fleet.endpoints[0])
        assert self.gcs.wait_heartbeat(sysid=1) is not None
        # a ground station arms once the autopilot has a GPS fix and origin (real ArduPlane
        # refuses for the first 25-35 s); ours waits for 30 s of simulated time since boot
        assert self.gcs.recv("GLOBAL_POSITION_INT", timeout=10.0, cond=lambda m: m.time_boot_ms >= 30_000)
        ack = self.gcs.upload(1, self.items)
        assert ack is not None and ack.type == 0
        assert self.gcs.command_long(1, 400, 1).result == mavlink.MAV_RESULT_ACCEPTED
        assert self.gcs.command_long(1, 300, 0, 0).result == mavlink.MAV_RESULT_ACCEPTED
        # ask for a denser position stream, as a GCS would for a track display
        assert self.gcs.command_long(1, 511, 33, 20_000).result == mavlink.MAV_RESULT_ACCEPTED

    def poll(self):
        lat0, lon0 = self.centre
        while True:
            m = self.gcs.conn.recv_match(type="GLOBAL_POSITION_INT", blocking=False)
            if m is None:
                return
            e, n, _u = geo.geodetic2enu(m.lat / 1e7, m.lon / 1e7, 0.0, lat0, lon0, 0.0)
            self.samples.append((m.time_boot_ms / 1000.0, float(e), float(n)))

    @property
    def sim_s(self) -> float:
        return self.samples[-1][0] if self.samples else 0.0

    def close(self):
        if hasattr(self, "gcs"):
            self.gcs.__exit__()
        self.fleet.stop()

    def measure(self) -> tuple[float, float, float, int]:
        """(mean radius m, min, max, direction: +1 clockwise / -1 counter-clockwise)."""
        t = np.array([s[0] for s in self.samples])
        e = np.array([s[1] for s in self.samples])
        n = np.array([s[2] for s in self.samples])
        keep = t >= t[-1] - MEASURE_LAST_S
        r = np.hypot(e[keep], n[keep])
        ang = np.unwrap(np.arctan2(n[keep], e[keep]))          # ENU: counter-clockwise positive
        direction = -1 if ang[-1] > ang[0] else 1
        return float(r.mean()), float(r.min()), float(r.max()), direction


def _fly(cases):
    flights = [_Flight(*c) for c in cases]
    try:
        for f in flights:
            f.start()
        end = time.monotonic() + FLIGHT_S / SPEEDUP * 3 + 10
        while time.monotonic() < end and min(f.sim_s for f in flights) < FLIGHT_S:
            for f in flights:
                f.poll()
            time.sleep(0.005)
        assert min(f.sim_s for f in flights) >= FLIGHT_S, [f.sim_s for f in flights]
        return [f.measure() for f in flights]
    finally:
        for f in flights:
            f.close()


@pytest.mark.timeout(60)
def test_px4_loiter_radius_within_3_percent_calm_and_10_mps_wind():
    (calm, windy, ccw) = _fly([("px4", 150.0, 0.0), ("px4", 150.0, 10.0), ("px4", -200.0, 10.0)])
    for (mean, lo, hi, direction), radius, want_dir in ((calm, 150, 1), (windy, 150, 1), (ccw, 200, -1)):
        assert direction == want_dir
        assert mean == pytest.approx(radius, rel=0.03), (mean, lo, hi)
        assert radius * 0.95 < lo and hi < radius * 1.05, (mean, lo, hi)


@pytest.mark.timeout(60)
def test_ardupilot_loiter_matches_the_real_arduplane_logs_and_holds_in_10_mps_wind():
    (ccw150, ccw200w6, cw150w10) = _fly([("ardupilot", -150.0, 0.0), ("ardupilot", -200.0, 6.0),
                                         ("ardupilot", 150.0, 10.0)])
    assert ccw150[3] == -1 and ccw200w6[3] == -1 and cw150w10[3] == 1
    assert ccw150[0] == pytest.approx(167.0, rel=0.015), ccw150       # real: 150 -> 167
    assert ccw200w6[0] == pytest.approx(218.0, rel=0.015), ccw200w6   # real: 200 -> 218 (calm)
    # 10 m/s wind: same circle as in calm air on average, and no excursion beyond 5 %
    assert cw150w10[0] == pytest.approx(ccw150[0], rel=0.03), cw150w10
    assert cw150w10[1] > 0.95 * ccw150[0] and cw150w10[2] < 1.05 * ccw150[0], cw150w10
