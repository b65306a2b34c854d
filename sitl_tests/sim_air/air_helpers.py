"""Helpers for the flight-model tests: mission items in local metres, flying, sampling."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from convoy_mav import geo
from convoy_mav.sim.aircraft import Aircraft, SimItem

ARDUPLANE_LOGS = Path(__file__).resolve().parents[3] / "shared" / "data" / "arduplane"

# the ArduPlane SITL field of the reference logs (CMAC)
HOME = (-35.3632621, 149.1652374, 584.09)

LOG_CASES = {   # file stem -> (commanded param3, wind m/s from 270)
    "ccw150": (-150.0, 0.0),
    "cw200": (200.0, 0.0),
    "ccw300": (-300.0, 0.0),
    "ccw200-wind6": (-200.0, 6.0),
}


def e7(east_m: float, north_m: float, home=HOME) -> tuple[int, int]:
    lat, lon, _ = geo.enu2geodetic(east_m, north_m, 0.0, *home)
    return round(lat * 1e7), round(lon * 1e7)


class Mission:
    """Builds a stored mission for a personality (ArduPilot gets its home slot 0)."""

    def __init__(self, personality: str, home=HOME):
        self.home = home
        self.items: list[SimItem] = []
        if personality == "ardupilot":
            self.items.append(SimItem(0, 0, 16, 0, 0, 0, 0, round(home[0] * 1e7),
                                      round(home[1] * 1e7), home[2]))

    def add(self, command: int, *, p1=0.0, p2=0.0, p3=0.0, p4=0.0, at=None, alt=100.0,
            frame=6) -> int:
        x, y = e7(*at, home=self.home) if at is not None else (0, 0)
        seq = len(self.items)
        self.items.append(SimItem(seq, frame, command, p1, p2, p3, p4, x, y, alt))
        return seq


def make(personality: str = "ardupilot", home=HOME, **kw) -> Aircraft:
    return Aircraft(personality=personality, home_lat_deg=home[0], home_lon_deg=home[1],
                    home_alt_amsl_m=home[2], **kw)


def fly(a: Aircraft, seconds: float, dt: float = 0.1, until=None):
    """Step the aircraft; return (events with their times, samples array t,e,n,up,course_deg)."""
    events, rows = [], []
    for _ in range(int(round(seconds / dt))):
        for ev in a.step(dt):
            events.append((a.time_s, ev))
        rows.append((a.time_s, a.east_m, a.north_m, a.relative_alt_m, a.heading_deg,
                     a.roll_deg, a.airspeed_mps))
        if until is not None and until(a):
            break
    return events, np.array(rows)


def radii(samples: np.ndarray, center: tuple[float, float], t_from: float) -> np.ndarray:
    k = samples[:, 0] >= t_from
    return np.hypot(samples[k, 1] - center[0], samples[k, 2] - center[1])


def swept_turns(samples: np.ndarray, center: tuple[float, float], t_from: float) -> float:
    """Signed turns about a centre (+ counter-clockwise)."""
    k = samples[:, 0] >= t_from
    ang = np.unwrap(np.arctan2(samples[k, 2] - center[1], samples[k, 1] - center[0]))
    return float(ang[-1] - ang[0]) / (2 * math.pi)


