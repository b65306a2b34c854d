"""Relief in flight (issue 18): when the aircraft a relief takes a slot from may leave (pure;
`control.fleet` feeds it the relief's timing error and sends the relieved one home).

A relief (missions.relief_sorties) flies its slot's flight whole laps later, one layer apart
from the aircraft it relieves, and is released from its hold by position into that slot. The
relieved one leaves only once the relief is *measured* on the slot: on its circle, settled,
and within `tolerance_s` of the slot's point (its error against the fleet's, as phase keeping
measures it) without a break for `hold_s` of its own clock (one lap by default: every part of
the slot's lap has then been flown by the relief). Until then the two fly the slot together, so
the convoy never loses that slot; if the relief never gets there the relieved one stays (its
battery reserve is for that) and `start` says so.

Times are the aircraft's own vehicle seconds after T0.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Swap:
    """One relief: who takes whose slot, planned and measured times (s after T0)."""

    relieved: str
    relief: str
    slot: str
    planned_on_slot_s: float | None     # the relief's first planned entry on the slot
    on_slot_s: float | None = None      # measured: first within tolerance, unbroken since
    leave_s: float | None = None        # the relieved one sent home
    landed_s: float | None = None       # the relieved one disarmed on the ground
    command: str = ""                   # what was sent to send it home
    error: str = ""                     # why it could not be sent home
    errors_s: list[float] = field(default_factory=list)    # the relief's slot error while judged

    def to_json(self) -> dict:
        r = lambda v: None if v is None else round(v, 2)    # noqa: E731
        return {"relieved": self.relieved, "relief": self.relief, "slot": self.slot,
                "planned_on_slot_s": r(self.planned_on_slot_s), "on_slot_s": r(self.on_slot_s),
                "leave_s": r(self.leave_s), "landed_s": r(self.landed_s), "command": self.command,
                "error": self.error}


class ReliefJudge:
    """Decides, sample by sample, when a relief is on its slot (see the module)."""

    def __init__(self, swap: Swap, *, tolerance_s: float, hold_s: float):
        self.swap, self.tolerance_s, self.hold_s = swap, tolerance_s, hold_s
        self._since: float | None = None

    def update(self, t_s: float, error_s: float | None, settled: bool) -> bool:
        """A sample of the relief (its slot error against the fleet, s; None: not on its circle).
        True once the relieved one may leave."""
        if self.swap.leave_s is not None:
            return False
        if error_s is None or not settled or abs(error_s) > self.tolerance_s:
            self._since = None
            return False
        if self._since is None:
            self._since = t_s
        self.swap.errors_s.append(error_s)
        if self.swap.on_slot_s is None or self._since > self.swap.on_slot_s:
            self.swap.on_slot_s = self._since
        return t_s - self._since >= self.hold_s
