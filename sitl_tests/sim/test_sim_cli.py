"""`convoy-mav sim` as a user runs it: connection strings printed, vehicles answer, SIGTERM and
Ctrl-C stop cleanly, bad values give one-line errors; and the benchmark prints its figures."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from sim_helpers import Gcs

from sitl_net import free_udp_port

CLI = [sys.executable, "-m", "convoy_mav"]


def _start(*args):
    return subprocess.Popen(CLI + ["sim", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _endpoints(proc, n, timeout=10.0):
    found = []
    end = time.monotonic() + timeout
    while len(found) < n and time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            break
        found += re.findall(r"(udpout:127\.0\.0\.1:\d+)", line)
    return found


@pytest.mark.timeout(40)
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sim_command_serves_vehicles_and_stops_on_signal(tmp_path, sig):
    port = free_udp_port()
    proc = _start("--vehicles", "2", "--autopilot", "px4", "--port", str(port), "--speedup", "5",
                  "--wind", "8,270", "--home", "47.397742,8.545594,488", "--state-dir", str(tmp_path),
                  "--signing-key", "a" * 64)
    try:
        eps = _endpoints(proc, 2)
        assert len(eps) == 2 and eps[0].endswith(str(port))
        with Gcs(eps[1], key=bytes.fromhex("a" * 64)) as gcs:
            hb = gcs.wait_heartbeat(sysid=2)
            assert hb is not None and hb.autopilot == 12 and hb.get_signed()
            pos = gcs.recv("GLOBAL_POSITION_INT", sysid=2)
            assert pos.lat == pytest.approx(473977420, abs=20) and pos.lon == pytest.approx(85455940, abs=20)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=10)
        assert proc.returncode == 0, err
        assert "stopped" in out
        assert sorted(p.name for p in Path(tmp_path).iterdir()) == ["vehicle-1.json", "vehicle-2.json"]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


@pytest.mark.timeout(30)
@pytest.mark.parametrize("args, field", [
    (["--vehicles", "0"], "--vehicles"), (["--wind", "10"], "--wind"), (["--home", "95,8"], "--home"),
    (["--loss", "1.5"], "--loss"), (["--speedup", "-2"], "--speedup"), (["--port", "80"], "--port"),
    (["--autopilot", "inav"], "--autopilot"), (["--state-dir", "/proc/no/such"], "state file"),
])
def test_bad_values_give_one_line_errors(args, field):
    if field == "state file":
        args = args + ["--port", str(free_udp_port())]
    r = subprocess.run(CLI + ["sim", *args], capture_output=True, text=True, timeout=20)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in r.stderr, r.stderr


@pytest.mark.timeout(30)
def test_port_in_use_is_a_one_line_error():
    port = free_udp_port()
    first = _start("--port", str(port))
    try:
        assert _endpoints(first, 1)
        r = subprocess.run(CLI + ["sim", "--port", str(port)], capture_output=True, text=True, timeout=20)
        assert r.returncode == 2 and "port" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=10)


@pytest.mark.timeout(30)
def test_benchmark_prints_figures():
    r = subprocess.run([sys.executable, "-m", "convoy_mav.sim.bench", "--seconds", "0.5", "--counts", "1,2"],
                       capture_output=True, text=True, timeout=25)
    assert r.returncode == 0, r.stderr
    rows = [ln.split() for ln in r.stdout.splitlines() if re.match(r"\s+\d+\s+\d", ln)]
    assert [row[0] for row in rows] == ["1", "2"]
    assert all(float(row[1]) > 1.0 and float(row[2]) > 10 for row in rows)
