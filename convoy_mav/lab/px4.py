"""PX4's own SITL (SIH fixed-wing, airframe 10041 sihsim_airplane): a fleet runner.

PX4 is not part of this project: build it from PX4's source (shared/reference/px4-sitl.md) and
name the built tree (`.../build/px4_sitl_default`) in PX4_SITL_DIR. Instance N runs in its own
fresh working directory `workdir/instance_N` (`bin/px4 -i N -d etc`), is MAV_SYS_ID N+1 (or
sysid_base+N, set through PX4's instance number), and sends its ground link from UDP 18570+N to
127.0.0.1:14550: one `udpin:127.0.0.1:14550` link carries the whole fleet, routed by sysid.
Those ports are PX4's fixed ones, which is one more reason it only ever runs inside a private
network namespace (`netns`): nothing it sends can leave loopback, nothing else shares the ports.

`PX4_HOME_ALT=0` is needed on this PX4 snapshot (TECS otherwise starts its altitude reference
at 0 before the estimator knows the height above sea level and flies into the ground), so the
home altitude is always 0 m AMSL; missions use altitudes relative to home, so this changes
nothing the plan depends on. PX4 SIH runs at real time (no speed-up).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

from convoy_mav.errors import ConvoyMavError
from convoy_mav.lab.netns import in_private_netns

ENV_VAR = "PX4_SITL_DIR"
GCS_URL = "udpin:127.0.0.1:14550"
DEFAULT_HOME = (47.397742, 8.545594)          # PX4_HOME_LAT / PX4_HOME_LON defaults
# streams PX4's SITL sends at 50 Hz on the ground link that the ground side never reads: asked
# down (MAV_CMD_SET_MESSAGE_INTERVAL, as any GCS may) so one Python link can carry a fleet
HEAVY_STREAMS = {85: "POSITION_TARGET_LOCAL_NED", 32: "LOCAL_POSITION_NED", 83: "ATTITUDE_TARGET",
                 36: "SERVO_OUTPUT_RAW", 31: "ATTITUDE_QUATERNION", 30: "ATTITUDE"}
HEAVY_STREAM_INTERVAL_US = 200_000


class Px4Error(ConvoyMavError):
    """PX4's SITL could not be found or started."""


def build_dir_from_env() -> Path | None:
    v = os.environ.get(ENV_VAR)
    if not v:
        return None
    d = Path(v)
    if not (d / "bin" / "px4").is_file() or not (d / "etc" / "init.d-posix" / "rcS").is_file():
        raise Px4Error(f"{ENV_VAR}={d}: no bin/px4 and etc/init.d-posix/rcS; expected a built px4_sitl_default")
    return d


def commit_of(build: Path) -> str | None:
    """The PX4 commit the tree was built from (HEAD of its source tree), if known."""
    try:
        out = subprocess.run(["git", "-C", str(Path(build).resolve().parents[1]), "rev-parse", "HEAD"],
                             capture_output=True, text=True, timeout=10)
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


class Px4Fleet:
    """`count` PX4 SIH fixed-wing instances, sysids 1..count; a context manager that stops them."""

    def __init__(self, build: Path, count: int, workdir: Path | None = None, *,
                 home: tuple[float, float] = DEFAULT_HOME, keep: bool = False):
        if not 1 <= count <= 20:
            raise Px4Error(f"count: {count}; expected 1..20 PX4 instances")
        self.build = Path(build)
        self.count = count
        self._own_dir = workdir is None
        self.workdir = Path(workdir) if workdir is not None else None
        self.home = home
        self.keep = keep
        self.procs: list[subprocess.Popen] = []
        self.logs: list[Path] = []

    @property
    def sysids(self) -> list[int]:
        return list(range(1, self.count + 1))

    def start(self) -> "Px4Fleet":
        if not in_private_netns():
            raise Px4Error("PX4 SITL only runs inside a private network namespace; run under "
                           "`unshare -n bash -c 'ip link set lo up && exec \"$@\"' _ COMMAND`")
        if self.workdir is None:
            import tempfile
            self.workdir = Path(tempfile.mkdtemp(prefix="convoy-mav-px4-"))
        env = dict(os.environ, PX4_SIM_MODEL="sihsim_airplane", PX4_SIMULATOR="sihsim", HEADLESS="1",
                   PX4_HOME_LAT=repr(float(self.home[0])), PX4_HOME_LON=repr(float(self.home[1])),
                   PX4_HOME_ALT="0.0")
        for n in range(self.count):
            d = self.workdir / f"instance_{n}"
            if d.exists():
                shutil.rmtree(d)                 # a fresh vehicle: no eeprom, no parameter file
            d.mkdir(parents=True)
            log = d / "px4.log"
            self.logs.append(log)
            with open(log, "wb") as fh:
                self.procs.append(subprocess.Popen(
                    [str(self.build / "bin" / "px4"), "-i", str(n), "-d", str(self.build / "etc")],
                    cwd=d, env=env, stdin=subprocess.DEVNULL, stdout=fh, stderr=subprocess.STDOUT,
                    start_new_session=True))
        time.sleep(1.0)
        dead = [n for n, p in enumerate(self.procs) if p.poll() is not None]
        if dead:
            tail = self.log_tail(dead[0])
            self.stop()
            raise Px4Error(f"PX4 instance {dead[0]} exited at start: {tail[-300:]}")
        return self

    def quiet_streams(self, link, timeout_s: float = 60.0) -> None:
        """Ask each instance to send the HEAVY_STREAMS at 5 Hz instead of 50 (once heard)."""
        link.wait_vehicles(sysids=self.sysids, timeout_s=timeout_s)
        for sid in self.sysids:
            for msg_id in HEAVY_STREAMS:
                link.send(lambda mav, s=sid, m=msg_id: mav.command_long_send(
                    s, 1, 511, 0, m, HEAVY_STREAM_INTERVAL_US, 0, 0, 0, 0, 0))

    def stop(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGTERM)     # its own session: this px4 only
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + 10.0
        for p in self.procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait(timeout=5.0)
        self.procs = []
        if self._own_dir and not self.keep and self.workdir is not None:
            shutil.rmtree(self.workdir, ignore_errors=True)

    def __enter__(self) -> "Px4Fleet":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def log_tail(self, n: int = 0, lines: int = 20) -> str:
        try:
            return "\n".join(self.logs[n].read_text(errors="replace").splitlines()[-lines:])
        except (OSError, IndexError):
            return ""
