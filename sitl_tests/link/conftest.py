"""Fixtures for the link tests: real MAVLink peers on 127.0.0.1, each stopped in a finally."""

from __future__ import annotations

import pytest

from link_peers import mavsdk_vehicle


@pytest.fixture
def mavsdk_server():
    with mavsdk_vehicle(7) as v:
        yield v


@pytest.fixture(autouse=True)
def no_threads_left_behind():
    """Every link, heartbeat, upload and start thread a test starts is gone when it ends."""
    import threading
    import time

    ours = ("mav-rx", "mav-hb", "upload ", "started ", "released ", "speed ", "convoy-mav-fleet")
    yield
    deadline = time.monotonic() + 3.0
    while True:
        left = [t.name for t in threading.enumerate() if t.name.startswith(ours) and t.is_alive()]
        if not left or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    assert not left, f"threads still running after the test: {left}"
