"""A scenario without convoy.ground_alt_m flown with `dryrun --connect` on vehicles standing at
584 m (fake vehicles started with `convoy-mav sim --home LAT,LON,584`, as a user starts a SITL):
the dry run plans again with the vehicles' home and takes it as the convoy's ground (it said
"-464.0 m relative to the launch point" before), and says so in its log, plan.json and report.md.
A ground the scenario gives is kept, and refused when it puts the aircraft below the launch."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time

import pytest

from convoy_mav.cli import main
from sitl_net import free_udp_port

CLI = [sys.executable, "-m", "convoy_mav"]

SCENARIO = """
name = "noground"
[convoy]
lat_deg = -35.3524466
lon_deg = 149.1751376
{ground}
[launch]
lat_deg = -35.363262
lon_deg = 149.165237
heading_deg = 0.0            # the way `convoy-mav sim` lines its vehicles up
[sensor]
radius_m = 200.0
[aircraft]
count = 1
airspeed_mps = 22.0
max_bank_deg = 35.0
tracking_margin_m = 30.0
altitude_m = 120.0
[autopilot]
navl1_period_s = 15
"""


def _sim(*args):
    """`convoy-mav sim` as a user runs it; (process, its endpoints) once it has printed them."""
    proc = subprocess.Popen(CLI + ["sim", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    found, lines = [], []
    end = time.monotonic() + 15.0
    while not found and time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        found = re.findall(r"(udpout:127\.0\.0\.1:\d+)", line)
    return proc, found, lines


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()


@pytest.mark.timeout(180)
def test_dryrun_connect_takes_the_vehicles_home_as_the_ground_not_given(tmp_path, capsys):
    port = free_udp_port()
    proc, eps, said = _sim("--port", str(port), "--home", "-35.363262,149.165237,584", "--speedup", "10")
    try:
        assert eps == [f"udpout:127.0.0.1:{port}"], said
        # a ground the scenario gives is the user's: kept, and refused below the launch (nothing sent)
        given = tmp_path / "given.toml"
        given.write_text(SCENARIO.format(ground="ground_alt_m = 0.0"))
        rc = main(["dryrun", str(given), "--connect", eps[0], "--out", str(tmp_path / "given"),
                   "--laps", "1", "--start", "common", "--no-land"])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and "(0.0 m AMSL, convoy.ground_alt_m) puts the aircraft -464.0 m" in err[0], err
        assert not (tmp_path / "given").exists()

        sc = tmp_path / "noground.toml"
        sc.write_text(SCENARIO.format(ground=""))
        out = tmp_path / "out"
        rc = main(["dryrun", str(sc), "--connect", eps[0], "--out", str(out), "--laps", "1", "--start", "common",
                   "--no-land"])
        cap = capsys.readouterr()
    finally:
        _stop(proc)
    assert rc == 0, (cap.err, cap.out[-3000:])
    rep = json.loads((out / "report.json").read_text())
    assert rep["passed"], rep["failures"]
    log = cap.out.splitlines()
    assert ("convoy ground 0.0 m AMSL (convoy.ground_alt_m not given: the launch ground; launch.alt_amsl_m not "
            "given either: 0 m, which `dryrun --connect` replaces with the vehicles' home)") in log
    i = log.index("planned again with what the vehicles say:")
    assert "  home is 584 m above sea level, the plan assumed 0 m (scenario launch.alt_amsl_m)" in log[i + 1:i + 4]
    assert ("  convoy ground 584.0 m AMSL (convoy.ground_alt_m not given: the launch ground, the vehicles' home "
            "altitude)") in log[i + 1:i + 4], log
    doc = json.loads((out / "plan" / "plan.json").read_text())
    assert doc["convoy_ground_from"] == "vehicles' home"
    assert doc["convoy_alt_amsl_m"] == pytest.approx(584.0, abs=0.5) == doc["launch_alt_amsl_m"]
    assert doc["aircraft"][0]["altitude_m"] == pytest.approx(120.0, abs=1e-6)   # 120 m above home, as asked
    assert rep["planned"]["convoy_ground_from"] == "vehicles' home" and rep["flown"]["replanned"] is True
    md = (out / "report.md").read_text()
    assert "- convoy ground 584.0 m AMSL (convoy.ground_alt_m not given: the launch ground, the vehicles' home altitude)" in md
    assert "- planned again with what the vehicles say:" in md
