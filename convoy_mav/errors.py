"""One exception hierarchy for the whole tool.

Every error a user can cause is a ConvoyMavError whose message is one line naming the field,
item or MAVLink message, the bad value, and what was expected. The CLI prints it and exits 2.
Modules may define their own subclasses next to the code that raises them.
"""

from __future__ import annotations


class ConvoyMavError(Exception):
    """Base of every error convoy-mav reports to a user (never shown as a traceback).

    A refusal with several reasons (several aircraft, several parameters) gives them apart:
    `ConvoyMavError(headline, reasons=[...])`, one reason per aircraft and reason. `str(exc)` is
    still one line ("headline: reason; reason"), for logs and library users; the CLI prints the
    headline, then each reason on its own line (`lines()`).
    """

    def __init__(self, *args, reasons=()):
        self.reasons: tuple[str, ...] = tuple(str(r) for r in reasons)
        self.headline: str = str(args[0]) if args else ""
        if self.reasons:
            args = (f"{self.headline}: " + "; ".join(self.reasons) if self.headline
                    else "; ".join(self.reasons), *args[1:])
        super().__init__(*args)

    def lines(self) -> list[str]:
        """The message as printed: one line, or the headline and then one line per reason when
        there are several."""
        if len(self.reasons) < 2:
            return [str(self)]
        head = self.headline or "refused"
        return [f"{head} ({len(self.reasons)} reasons):", *self.reasons]


class ScenarioError(ConvoyMavError, ValueError):
    """A scenario file or value is invalid. `field` is the dotted key, e.g. 'aircraft.max_bank_deg'."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}")


class PlanError(ConvoyMavError):
    """The scenario is valid but cannot be planned as asked."""


class MissionError(ConvoyMavError):
    """A mission cannot be built or flown by the target autopilot (names aircraft and item)."""


class FormatError(ConvoyMavError, ValueError):
    """A mission or plan file cannot be read or written."""


class LinkError(ConvoyMavError):
    """A MAVLink exchange with a vehicle failed."""
