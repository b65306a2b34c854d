"""convoy-mav: optimal multi-UAV convoy protection, as missions real autopilots fly.

Layers, each importing only the ones before it:
planner (pure maths) -> scenario / plan -> missions / formats -> link -> sim -> dryrun -> cli.
Nothing happens at import time.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]
