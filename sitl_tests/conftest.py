"""Shared test fixtures. Network tests use 127.0.0.1 only, on ports picked here."""

from __future__ import annotations

from pathlib import Path

import pytest
from sitl_net import free_tcp_port, free_udp_port  # noqa: F401  (re-exported for fixtures)

REPO = Path(__file__).resolve().parents[1]
MISSIONS = REPO / "missions"
SHARED = REPO.parent / "shared"
ARDUPLANE_LOGS = SHARED / "data" / "arduplane"


@pytest.fixture
def udp_port() -> int:
    return free_udp_port()


@pytest.fixture
def arduplane_logs() -> Path:
    if not ARDUPLANE_LOGS.is_dir():
        pytest.skip(f"ArduPlane logs not found at {ARDUPLANE_LOGS}")
    return ARDUPLANE_LOGS
