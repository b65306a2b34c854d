"""The real ArduPlane SITL loiters of shared/data/arduplane, read through the project's tlog
reader (itself checked against the data README's figures in sitl_tests/sim_air)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from convoy_mav import geo
from convoy_mav.formats.tlog import read_tlog

ARDUPLANE_LOGS = Path(__file__).resolve().parents[3] / "shared" / "data" / "arduplane"


def settled_track(log: str, last_s: float) -> dict[str, np.ndarray]:
    """The last `last_s` seconds of the log's loiter: time_s, east_m/north_m from the loiter
    centre the data README gives (700 m north of home, same altitude) and groundspeed_mps."""
    path = ARDUPLANE_LOGS / log
    if not path.is_file():
        pytest.skip(f"ArduPlane log not found at {path}")
    (tr,) = read_tlog(path).values()
    assert tr.home_lat_deg is not None
    alt = tr.home_alt_amsl_m
    clat, clon, _ = geo.enu2geodetic(0.0, 700.0, 0.0, tr.home_lat_deg, tr.home_lon_deg, alt)
    part = tr.since(tr.time_s[-1] - last_s)
    en = [geo.geodetic2enu(la, lo, alt, clat, clon, alt)[:2] for la, lo in zip(part.lat_deg, part.lon_deg)]
    e, n = np.array(en).T
    return {"time_s": part.time_s, "east_m": e, "north_m": n, "groundspeed_mps": part.groundspeed_mps}
