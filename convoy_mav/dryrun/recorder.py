"""Ground-side telemetry recorder: every MAVLink packet the ground station receives, as a .tlog.

Timestamps follow each vehicle's own clock (time_boot_ms), offset by a fixed epoch, the way the
ArduPlane logs in shared/data were re-timed: a fleet run sped up X times then reads back at
simulated time, and coverage is measured in the aircraft's time, not the host's.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

from convoy_mav.formats.tlog import TlogWriter


class TelemetryRecorder:
    """Callable for `start_fleet(on_message=...)`; thread-safe (one call per link reader thread)."""

    def __init__(self, path: str | Path, epoch_s: float | None = None):
        self.epoch_us = int((time.time() if epoch_s is None else epoch_s) * 1e6)
        self._writer = TlogWriter(path)
        self._lock = threading.Lock()
        self._boot_ms: dict[int, int] = {}
        self.records = 0

    def __call__(self, msg) -> None:
        if msg.get_type() == "BAD_DATA":
            return
        src = msg.get_srcSystem()
        boot = getattr(msg, "time_boot_ms", None)
        with self._lock:
            if boot is not None:
                self._boot_ms[src] = int(boot)
            last = self._boot_ms.get(src)
            if last is None or self._writer is None:
                return                      # no vehicle time yet for this system: nothing to stamp
            self._writer.write(msg.get_msgbuf(), self.epoch_us + last * 1000)
            self.records += 1

    def close(self) -> None:
        with self._lock:
            if self._writer is not None:
                self._writer.close()
                self._writer = None

    def __enter__(self) -> "TelemetryRecorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
