"""Private network namespaces for the real SITLs.

ArduPilot's and PX4's SITL bind 0.0.0.0; they may run only where no traffic can leave loopback.
`enter_private_netns()` moves the calling process (and every thread and child it starts later)
into a new network namespace with only `lo`, brought up. The ground side must then run in the
same process or its children, since each namespace has a loopback of its own.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import subprocess
import threading
from pathlib import Path

from convoy_mav.errors import ConvoyMavError

CLONE_NEWNET = 0x40000000          # <sched.h>


class NetnsError(ConvoyMavError):
    """A private network namespace could not be had."""


def interfaces() -> list[str]:
    """Network interfaces of the calling thread's namespace (from /proc: /sys/class/net shows the
    namespace sysfs was mounted in, not the caller's)."""
    for path in ("/proc/thread-self/net/dev", "/proc/self/net/dev"):
        try:
            lines = Path(path).read_text().splitlines()[2:]     # two header lines
        except OSError:
            continue
        return sorted(line.split(":", 1)[0].strip() for line in lines if ":" in line)
    return []


def in_private_netns() -> bool:
    """True when loopback is the only interface: nothing sent here can leave the machine."""
    return interfaces() == ["lo"]


def enter_private_netns() -> None:
    """Make this process's network namespace a private, loopback-only one (no-op if it is already).

    Needs root (or CAP_SYS_ADMIN). Must be called before other threads exist: a thread keeps the
    namespace it was started in."""
    if in_private_netns():
        _lo_up()
        return
    if threading.active_count() > 1:
        raise NetnsError(f"cannot enter a private network namespace with {threading.active_count()} threads "
                         f"running; run the command under `unshare -n` instead")
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    if libc.unshare(CLONE_NEWNET) != 0:
        err = ctypes.get_errno()
        raise NetnsError(f"unshare(CLONE_NEWNET): {os.strerror(err)}; run as root, or under "
                         f"`unshare -n bash -c 'ip link set lo up && exec \"$@\"' _ COMMAND`")
    _lo_up()
    if not in_private_netns():
        raise NetnsError(f"after unshare the interfaces are {interfaces()}; expected only lo")


def _lo_up() -> None:
    try:
        subprocess.run(["ip", "link", "set", "lo", "up"], check=True, capture_output=True, timeout=10)
    except (OSError, subprocess.SubprocessError) as exc:
        raise NetnsError(f"ip link set lo up: {exc}") from None
