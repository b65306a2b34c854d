"""Negative coordinates and other signed values typed as people type them (`--home -35.36,149.16`,
no `=`), through the real `convoy-mav` command: southern and western hemispheres reach the
vehicles, and a signed value given to an option of another sub-command reaches that option's own
check instead of argparse's "expected one argument"."""

from __future__ import annotations

import re
import subprocess
import sys
import time

import pytest
from sim_helpers import Gcs

from sitl_net import free_udp_port

CLI = [sys.executable, "-m", "convoy_mav"]


def _first_endpoint(proc, timeout_s=10.0) -> str | None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            return None
        m = re.search(r"(udpout:127\.0\.0\.1:\d+)", line)
        if m:
            return m.group(1)
    return None


@pytest.mark.timeout(40)
@pytest.mark.parametrize("home, lat, lon, alt", [
    ("-35.363262,149.165237", -35.363262, 149.165237, 0.0),        # ArduPilot SITL's CMAC: south, east
                                                                    # (no altitude given: 0 m AMSL)
    ("-33.447487,-70.673676,520", -33.447487, -70.673676, 520.0),  # Santiago: south, west
    ("-0.5,-78.5", -0.5, -78.5, 0.0),                               # both signs, short form
    ("47.397742,-122.3", 47.397742, -122.3, 0.0),                   # north, west
])
def test_sim_home_in_any_hemisphere_without_equals_sign(home, lat, lon, alt):
    port = free_udp_port()
    proc = subprocess.Popen(CLI + ["sim", "--vehicles", "1", "--port", str(port), "--home", home],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ep = _first_endpoint(proc)
        assert ep is not None, proc.stderr.read() if proc.poll() is not None else "no endpoint printed"
        with Gcs(ep) as gcs:
            assert gcs.wait_heartbeat(sysid=1) is not None
            ack = gcs.command_long(1, 512, 242)            # REQUEST_MESSAGE HOME_POSITION
            assert ack is not None and ack.result == 0
            h = gcs.recv("HOME_POSITION", sysid=1)
            assert h is not None
            assert h.latitude == pytest.approx(round(lat * 1e7), abs=1)
            assert h.longitude == pytest.approx(round(lon * 1e7), abs=1)
            assert h.altitude == pytest.approx(alt * 1000, abs=1)
            pos = gcs.recv("GLOBAL_POSITION_INT", sysid=1)
            assert pos.lat == pytest.approx(round(lat * 1e7), abs=20)
            assert pos.lon == pytest.approx(round(lon * 1e7), abs=20)
    finally:
        proc.terminate()
        proc.communicate(timeout=10)


@pytest.mark.parametrize("args, expected", [
    # the value reaches the option's own range check (before: "expected one argument")
    (["sim", "--home", "-95.0,10.0"], "latitude must be -90..90"),
    (["sim", "--home", "-35.3,-190"], "latitude must be -90..90 and longitude -180..180"),
    (["sim", "--wind", "-5,270"], "wind speed must be 0..60"),
    (["upload", "missions", "--dry-run", "--max-home-distance", "-5"], "--max-home-distance -5: expected >= 0 m"),
    (["start", "missions", "--connect", "udpout:127.0.0.1:9", "--time-scale", "-2.5"],
     "--time-scale -2.5: expected > 0"),
    (["dryrun", "missions/default.toml", "--loss", "-0.1"], None),
])
def test_signed_values_reach_each_options_own_check(args, expected):
    r = subprocess.run(CLI + args, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert "expected one argument" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    if expected:
        assert expected in r.stderr
