"""Opt-in tests against ArduPilot's own ArduPlane SITL (pytest marker `arduplane`).

They run when ARDUPLANE names the SITL binary built from ArduPilot's source (ARDUPLANE_DEFAULTS
its plane.parm, default: the source tree's Tools/autotest/models/plane.parm), and are skipped with
the reason otherwise. The SITL binds every address, so before any test here starts one, this
test process moves itself into a private network namespace with only loopback
(lab.netns.enter_private_netns, needs root), or the tests are skipped saying why. Each test starts
its SITL instances in temporary working directories and stops them.

    ARDUPLANE=~/ardupilot/build/sitl/bin/arduplane python -m pytest -m arduplane sitl_tests/arduplane
"""

from __future__ import annotations

import os

import pytest

_SKIP: str | None = None
if not os.environ.get("ARDUPLANE"):
    _SKIP = "ARDUPLANE is not set: name ArduPilot's ArduPlane SITL binary to run these tests"
else:
    from convoy_mav.errors import ConvoyMavError
    from convoy_mav.lab.arduplane import SitlBinary
    from convoy_mav.lab.netns import enter_private_netns

    try:
        SitlBinary.from_env()
        enter_private_netns()       # at collection: before any test starts a thread
    except ConvoyMavError as exc:
        _SKIP = f"ArduPlane SITL not usable here: {exc}"


def pytest_collection_modifyitems(config, items):
    here = os.path.dirname(__file__)
    for item in items:
        if str(item.fspath).startswith(here):
            item.add_marker(pytest.mark.arduplane)
            if _SKIP:
                item.add_marker(pytest.mark.skip(reason=_SKIP))
