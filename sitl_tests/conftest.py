"""Shared test fixtures. Network tests use 127.0.0.1 only, on ports picked here."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MISSIONS = REPO / "missions"
SHARED = REPO.parent / "shared"
ARDUPLANE_LOGS = SHARED / "data" / "arduplane"


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that is free right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def udp_port() -> int:
    return free_udp_port()


@pytest.fixture
def arduplane_logs() -> Path:
    if not ARDUPLANE_LOGS.is_dir():
        pytest.skip(f"ArduPlane logs not found at {ARDUPLANE_LOGS}")
    return ARDUPLANE_LOGS
