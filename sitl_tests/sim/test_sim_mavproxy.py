"""MAVProxy (a real third-party ground station, driven through its stdin) loads a .waypoints
file into a fake ArduPlane and reads it back unchanged."""

from __future__ import annotations

import os
import queue
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from pymavlink import mavwp
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from sim_helpers import CMAC

from convoy_mav.sim.fleet import Fleet

MAVPROXY = shutil.which("mavproxy.py") or str(Path(sys.executable).parent / "mavproxy.py")


class MavproxyProcess:
    """mavproxy.py with commands written to stdin; its output lines land on a queue."""

    def __init__(self, endpoint: str, cwd: Path):
        self.proc = subprocess.Popen(
            [MAVPROXY, f"--master={endpoint}", "--default-modules=wp", "--nowait"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            cwd=cwd, env={**os.environ, "HOME": str(cwd)})
        self.lines: queue.Queue[str] = queue.Queue()
        self.log: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.put(line)

    def send(self, command: str) -> None:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def wait_for(self, text: str, timeout: float = 15.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=0.2)
            except queue.Empty:
                if self.proc.poll() is not None:
                    return False
                continue
            self.log.append(line.rstrip())
            if text in line:
                return True
        return False

    def close(self) -> None:
        try:
            if self.proc.poll() is None:
                self.send("exit")
                self.proc.stdin.close()
                self.proc.wait(timeout=5)
        except (OSError, subprocess.TimeoutExpired, ValueError):
            pass
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait(timeout=5)
            self.proc.stdout.close()


def _write_mission(path: Path) -> mavwp.MAVWPLoader:
    lat, lon, alt = CMAC

    def item(seq, frame, cmd, p1=0.0, p2=0.0, p3=0.0, p4=0.0, x=0.0, y=0.0, z=0.0):
        return mavlink.MAVLink_mission_item_message(1, 1, seq, frame, cmd, 1 if seq == 0 else 0, 1,
                                                    p1, p2, p3, p4, x, y, z)

    wp = mavwp.MAVWPLoader()
    wp.add(item(0, 0, 16, x=lat, y=lon, z=alt))                 # home line = the vehicle's home
    wp.add(item(1, 3, 22, p1=15.0, z=80.0))
    wp.add(item(2, 3, 16, x=lat + 0.002, y=lon + 0.001, z=90.0))
    wp.add(item(3, 3, 18, p1=2.0, p3=120.0, x=lat + 0.003, y=lon - 0.002, z=95.5))
    wp.add(item(4, 3, 17, p3=-150.0, x=lat + 0.004, y=lon, z=100.0))
    wp.save(str(path))
    return wp


@pytest.mark.timeout(60)
def test_mavproxy_wp_load_then_list_reads_back_unchanged(tmp_path):
    src = tmp_path / "convoy.waypoints"
    sent = _write_mission(src)
    with Fleet(count=1, autopilot="ardupilot") as fleet:
        mp = MavproxyProcess(fleet.endpoints[0], tmp_path)
        try:
            # wp load only once the vehicle is seen (facts sheet: --cmd runs it too early)
            assert mp.wait_for("online system 1", 20), mp.log
            mp.send(f"wp load {src}")
            assert mp.wait_for("Flight plan received"), mp.log   # the vehicle's STATUSTEXT
            assert len(fleet.vehicles[0].mission) == 5
            mp.send("wp list")
            assert mp.wait_for("Saved 5 waypoints"), mp.log
            out = tmp_path / "readback.waypoints"
            mp.send(f"wp save {out}")
            assert mp.wait_for(str(out)), mp.log
        finally:
            mp.close()
    back = mavwp.MAVWPLoader()
    assert back.load(str(out)) == 5
    fields = ("command", "frame", "param1", "param2", "param3", "param4", "x", "y", "z", "autocontinue")
    for i in range(5):
        a, b = sent.wp(i), back.wp(i)
        assert {f: getattr(a, f) for f in fields} == pytest.approx({f: getattr(b, f) for f in fields},
                                                                   abs=1e-6), i
