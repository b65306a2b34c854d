"""`convoy-mav sim --home LAT,LON` without an altitude puts the vehicles at 0 m above sea level
(they stood at CMAC's 584 m wherever LAT,LON was) and says so; read back over MAVLink
(GLOBAL_POSITION_INT, HOME_POSITION) from the real command."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time

import pytest
from sim_helpers import Gcs

from sitl_net import free_udp_port

CLI = [sys.executable, "-m", "convoy_mav"]


def _run_and_read(home_args: list[str]):
    """(the lines `sim` printed, GLOBAL_POSITION_INT, HOME_POSITION) of vehicle 1."""
    port = free_udp_port()
    proc = subprocess.Popen(CLI + ["sim", "--port", str(port), *home_args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        lines, eps = [], []
        end = time.monotonic() + 15.0
        while not eps and time.monotonic() < end:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line.rstrip("\n"))
            eps = re.findall(r"(udpout:127\.0\.0\.1:\d+)", line)
        assert eps, lines
        with Gcs(eps[0]) as gcs:
            assert gcs.wait_heartbeat(sysid=1) is not None
            pos = gcs.recv("GLOBAL_POSITION_INT", timeout=5.0, sysid=1)
            home = None
            for _ in range(5):
                gcs.command_long(1, 512, 242)          # MAV_CMD_REQUEST_MESSAGE HOME_POSITION
                home = gcs.recv("HOME_POSITION", timeout=1.0, sysid=1)
                if home is not None:
                    break
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=10)
        assert proc.returncode == 0
        return lines, pos, home
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


@pytest.mark.timeout(60)
@pytest.mark.parametrize("home_args, alt_m, said", [
    (["--home", "45.5,6.1"], 0.0, "home 45.5000000, 6.1000000, 0.0 m AMSL (--home gave no altitude: 0 m; "
                                  "give LAT,LON,ALT for another)"),
    (["--home", "-33.4,-70.6,520"], 520.0, "home -33.4000000, -70.6000000, 520.0 m AMSL (from --home)"),
    ([], 584.0, "home -35.3632620, 149.1652370, 584.0 m AMSL (ArduPilot SITL's CMAC field, no --home given)"),
])
def test_sim_home_altitude_is_zero_unless_given_and_stated(home_args, alt_m, said):
    lines, pos, home = _run_and_read(home_args)
    assert said in lines, lines
    assert pos is not None and home is not None
    assert pos.alt / 1000.0 == pytest.approx(alt_m, abs=1.0)          # mm AMSL
    assert home.altitude / 1000.0 == pytest.approx(alt_m, abs=1.0)
    if home_args:
        lat, lon = (float(v) for v in home_args[1].split(",")[:2])
        assert home.latitude / 1e7 == pytest.approx(lat, abs=1e-6) and home.longitude / 1e7 == pytest.approx(lon, abs=1e-6)
