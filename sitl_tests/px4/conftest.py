"""Opt-in PX4 SITL tests (marker `px4`): they run when PX4_SITL_DIR names a built PX4 tree and the
process is inside a private network namespace, and skip with the reason otherwise:

    PX4_SITL_DIR=.../build/px4_sitl_default unshare -n bash -c \\
        'ip link set lo up && exec python -m pytest -m px4 sitl_tests/px4'
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from px4_sitl import Px4Fleet, build_dir, build_problem, private_netns_problem  # noqa: E402


@pytest.fixture(scope="module")
def px4_one(tmp_path_factory):
    """One fresh PX4 SIH fixed-wing instance (sysid 1), stopped after the module."""
    for why in (build_problem(), private_netns_problem()):
        if why:
            pytest.skip(why)
    fleet = Px4Fleet(build_dir(), 1, tmp_path_factory.mktemp("px4"))
    fleet.start()
    try:
        yield fleet
    finally:
        fleet.stop()
