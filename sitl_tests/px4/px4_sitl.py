"""Run PX4's own SITL (SIH fixed-wing, airframe 10041) for the opt-in tests and the fixture recorder.

PX4 is built outside the repository (shared/reference/px4-sitl.md); PX4_SITL_DIR names the built
tree (`.../build/px4_sitl_default`). PX4 sends its ground link from UDP 18570+N to the fixed
127.0.0.1:14550, so it may only run inside a private network namespace (helper rules): nothing
it sends can leave the namespace's loopback and no other process shares those ports. Run as

    unshare -n bash -c 'ip link set lo up && exec python -m pytest -m px4 sitl_tests/px4'

`private_netns_problem()` says why the current process is not in such a namespace (then the tests
skip). `Px4Fleet` (convoy_mav.lab.px4) starts N instances (instance N is MAV_SYS_ID N+1), each in
its own fresh working directory, and stops them (SIGTERM, then SIGKILL) by process id.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

ENV_VAR = "PX4_SITL_DIR"
GCS_URL = "udpin:127.0.0.1:14550"      # one link carries the whole fleet (routed by sysid)
HOME_LAT_DEG, HOME_LON_DEG = 47.397742, 8.545594   # PX4_HOME_LAT/LON defaults
HOME_ALT_AMSL_M = 0.0                 # PX4_HOME_ALT=0: needed on this PX4 snapshot (see recipe)


def build_dir() -> Path | None:
    """The built PX4 tree named by PX4_SITL_DIR, or None if unset."""
    v = os.environ.get(ENV_VAR)
    return Path(v) if v else None


def build_problem() -> str | None:
    d = build_dir()
    if d is None:
        return (f"{ENV_VAR} is not set (name PX4's build/px4_sitl_default; recipe: "
                f"shared/reference/px4-sitl.md)")
    if not (d / "bin" / "px4").is_file() or not (d / "etc" / "init.d-posix" / "rcS").is_file():
        return f"{ENV_VAR}={d}: no bin/px4 and etc/init.d-posix/rcS there; expected a built px4_sitl_default"
    return None


def private_netns_problem() -> str | None:
    """None inside a private network namespace (only a loopback interface, and it is up), else
    why not. /proc/self/net/dev lists this process's namespace (/sys/class/net may not)."""
    try:
        lines = Path("/proc/self/net/dev").read_text().splitlines()[2:]
    except OSError as exc:
        return f"cannot read /proc/self/net/dev ({exc})"
    names = [ln.split(":", 1)[0].strip() for ln in lines if ":" in ln]
    others = [n for n in names if n != "lo"]
    if others:
        return (f"not in a private network namespace (interfaces {', '.join(others)}); run "
                f"`unshare -n bash -c 'ip link set lo up && exec python -m pytest -m px4 sitl_tests/px4'`")
    try:
        up = subprocess.run(["ip", "-o", "link", "show", "lo"], capture_output=True, text=True,
                            timeout=5).stdout
    except (OSError, subprocess.SubprocessError):
        up = ""
    if "UP" not in up and "LOWER_UP" not in up:
        return "loopback is down in this namespace; run `ip link set lo up` first"
    return None


# the fleet runner is the lab's (the same one `python -m convoy_mav.lab.px4_dryrun` uses)
from convoy_mav.lab.px4 import Px4Fleet  # noqa: E402,F401
