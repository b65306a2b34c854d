"""Fixtures for the flight-model tests."""

from __future__ import annotations

import pytest

from air_helpers import ARDUPLANE_LOGS, LOG_CASES
from convoy_mav.formats.tlog import read_tlog


@pytest.fixture(scope="session")
def log_tracks():
    if not ARDUPLANE_LOGS.is_dir():
        pytest.skip(f"ArduPlane logs not found at {ARDUPLANE_LOGS}")
    out = {}
    for stem in LOG_CASES:
        (sysid, track), = read_tlog(ARDUPLANE_LOGS / f"arduplane-loiter-{stem}.tlog").items()
        out[stem] = track
    return out
