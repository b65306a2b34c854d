"""ArduPilot's ArduPlane SITL: command lines (pure) and a fleet runner (owns the processes).

Each instance i runs in its own working directory (its eeprom, logs and parameters), with
SERIAL0 listening on TCP 5760 + 10 i *without* waiting for a client (`--serial0 tcp:0`; the SITL
default `tcp:0:wait` holds the boot until a ground station connects), so a ground station
connects with `tcp:127.0.0.1:<port>` whenever it likes, as often as it likes.

The binary is not part of this project: build it from ArduPilot's source and name it in
`ARDUPLANE` (the parameter defaults, `Tools/autotest/models/plane.parm`, in
`ARDUPLANE_DEFAULTS`). Only ever run inside a private network namespace (`lab.netns`).
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from convoy_mav.errors import ConvoyMavError
from convoy_mav.lab.netns import in_private_netns

BASE_PORT = 5760
PORT_STRIDE = 10

# What the fake ArduPlane needs to fly like the SITL, like with like: the SITL's own airspeed
# and geodesy artifacts (sim.aircraft SIM_PITOT_SITL, SIM_EARTH_SITL), and the values
# Tools/autotest/models/plane.parm (the SITL's defaults, ArduPilot 2025-07) sets where the
# fake's firmware defaults differ.
SITL_LIKE_PARAMS: dict[str, float] = {
    "SIM_PITOT_SITL": 1.0,
    "SIM_EARTH_SITL": 1.0,        # its world: ArduPilot's flat sphere (SIM_Aircraft::update_position)
    "WP_RADIUS": 50.0,            # plane.parm (firmware default 90)
    "WP_LOITER_RAD": 80.0,        # plane.parm (firmware default 60)
    "ROLL_LIMIT_DEG": 65.0,       # plane.parm: the SITL banks to 65 deg whatever the plan assumes
    "RLL2SRV_TCONST": 0.25,       # plane.parm (firmware default 0.5): a quicker roll
    "SIM_WIND_T_ALT": 60.0,       # SITL's SIM_WIND_T 0 / SIM_WIND_T_ALT 60: sqrt profile below 60 m
}


class SitlError(ConvoyMavError):
    """The SITL could not be found or started."""


@dataclass(frozen=True)
class SitlBinary:
    """Where the ArduPlane SITL binary and its parameter defaults are."""

    binary: Path
    defaults: Path

    @classmethod
    def from_env(cls) -> "SitlBinary | None":
        """From ARDUPLANE / ARDUPLANE_DEFAULTS; None when ARDUPLANE is unset. The defaults fall
        back to Tools/autotest/models/plane.parm of the source tree the binary was built in."""
        b = os.environ.get("ARDUPLANE")
        if not b:
            return None
        binary = Path(b)
        d = os.environ.get("ARDUPLANE_DEFAULTS")
        defaults = Path(d) if d else binary.resolve().parents[3] / "Tools/autotest/models/plane.parm"
        for what, p in (("ARDUPLANE", binary), ("ARDUPLANE_DEFAULTS", defaults)):
            if not p.is_file():
                raise SitlError(f"{what}={p}: no such file")
        return cls(binary, defaults)

    def commit(self) -> str | None:
        """The ArduPilot commit the binary was built from (its source tree's HEAD), if known."""
        try:
            out = subprocess.run(["git", "-C", str(self.defaults.parent), "rev-parse", "HEAD"],
                                 capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout.strip() or None


@dataclass(frozen=True)
class SitlInstance:
    """One ArduPlane SITL instance. Home: latitude, longitude (degrees), altitude AMSL (metres),
    heading (degrees compass: the aircraft is lined up on it)."""

    index: int
    sysid: int
    home: tuple[float, float, float, float]
    speedup: float = 10.0
    params: dict[str, float] = field(default_factory=dict)   # set at boot, over the defaults

    @property
    def port(self) -> int:
        return BASE_PORT + PORT_STRIDE * self.index

    @property
    def endpoint(self) -> str:
        return f"tcp:127.0.0.1:{self.port}"


def sitl_command(b: SitlBinary, inst: SitlInstance, extra_defaults: Path | None = None) -> list[str]:
    """The command line of one instance (pure)."""
    lat, lon, alt, hdg = inst.home
    defaults = str(b.defaults) + (f",{extra_defaults}" if extra_defaults else "")
    return [str(b.binary), "--model", "plane", "--speedup", f"{inst.speedup:g}", "--defaults", defaults,
            f"-I{inst.index}", "--sysid", str(inst.sysid), "--wipe",
            "--home", f"{lat:.7f},{lon:.7f},{alt:.2f},{hdg:.1f}", "--serial0", "tcp:0"]


def param_file_text(params: dict[str, float]) -> str:
    """A parameter defaults file (`NAME VALUE` lines), as --defaults reads it."""
    return "".join(f"{k} {v:g}\n" for k, v in sorted(params.items()))


class ArduPlaneFleet:
    """N ArduPlane SITL instances, started on enter and stopped (all of them) on exit.

    `endpoints` are the ground station's connection strings, in instance order (sysid
    sysid_base + i)."""

    def __init__(self, count: int, *, home: tuple[float, float, float, float], speedup: float = 10.0,
                 sysid_base: int = 1, params: dict[str, float] | None = None,
                 binary: SitlBinary | None = None, headings_deg: list[float] | None = None,
                 keep_dir: str | Path | None = None, boot_timeout_s: float = 60.0):
        if binary is None:
            binary = SitlBinary.from_env()
        if binary is None:
            raise SitlError("ARDUPLANE is not set: name the ArduPlane SITL binary built from ArduPilot's source")
        self.binary = binary
        heads = headings_deg or [home[3]] * count
        self.instances = [SitlInstance(i, sysid_base + i, (home[0], home[1], home[2], heads[i]), speedup,
                                       dict(params or {})) for i in range(count)]
        self.keep_dir = Path(keep_dir) if keep_dir else None
        self.boot_timeout_s = boot_timeout_s
        self._procs: list[subprocess.Popen] = []
        self._tmp: str | None = None

    @property
    def endpoints(self) -> list[str]:
        return [i.endpoint for i in self.instances]

    def start(self) -> "ArduPlaneFleet":
        if not in_private_netns():
            raise SitlError("refusing to start SITL outside a private network namespace (it binds every "
                            "address); call lab.netns.enter_private_netns() first, or run under `unshare -n`")
        root = self.keep_dir or Path(self._mk_tmp())
        root.mkdir(parents=True, exist_ok=True)
        try:
            for inst in self.instances:
                wd = root / f"sitl{inst.index}"
                wd.mkdir(exist_ok=True)
                extra = None
                if inst.params:
                    extra = wd / "extra.parm"
                    extra.write_text(param_file_text(inst.params))
                log = open(wd / "sitl.log", "wb")
                self._procs.append(subprocess.Popen(sitl_command(self.binary, inst, extra), cwd=wd,
                                                    stdout=log, stderr=subprocess.STDOUT,
                                                    stdin=subprocess.DEVNULL, start_new_session=True))
                log.close()
            for inst, proc in zip(self.instances, self._procs):
                self._wait_port(inst, proc)
        except BaseException:
            self.stop()
            raise
        return self

    def _mk_tmp(self) -> str:
        self._tmp = tempfile.mkdtemp(prefix="convoy-mav-sitl-")
        return self._tmp

    def _wait_port(self, inst: SitlInstance, proc: subprocess.Popen) -> None:
        deadline = time.monotonic() + self.boot_timeout_s
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                raise SitlError(f"ArduPlane SITL instance {inst.index} exited with code {proc.returncode} "
                                f"before listening on TCP {inst.port}")
            try:
                with socket.create_connection(("127.0.0.1", inst.port), timeout=0.5):
                    return
            except OSError:
                time.sleep(0.2)
        raise SitlError(f"ArduPlane SITL instance {inst.index}: TCP {inst.port} not listening after "
                        f"{self.boot_timeout_s:g} s")

    def take_out(self, index: int) -> None:
        """Instance `index` gone for good, as an aircraft lost in the air: killed, not stopped."""
        p = self._procs[index]
        if p.poll() is None:
            p.kill()
            p.wait(timeout=5)

    def stop(self) -> None:
        for p in self._procs:
            if p.poll() is None:
                p.terminate()
        for p in self._procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)
        self._procs.clear()
        if self._tmp:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def __enter__(self) -> "ArduPlaneFleet":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
