"""Fixtures for the link tests: real MAVLink peers on 127.0.0.1, each stopped in a finally."""

from __future__ import annotations

import pytest

from link_peers import mavsdk_vehicle


@pytest.fixture
def mavsdk_server():
    with mavsdk_vehicle(7) as v:
        yield v
