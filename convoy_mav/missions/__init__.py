"""Missions: a Plan turned into each aircraft's MAVLink mission items, in its autopilot's dialect.

    from convoy_mav.missions import build_missions
    fleet, missions, seqs = build_missions(plan)          # {name: [MissionItem, ...]}

`timeline` lays out and times each flight (pure geometry, the plan's wind), `build` picks the
join times, transit layers and checks, `ardupilot` / `px4` write the items and know what each
autopilot refuses. Files are written by convoy_mav.export and convoy_mav.formats.
"""

import importlib

# loaded on first use: a module that needs only MissionItem (the upload path) must not pay for
# the planner, the timeline and the geodesy at start-up
_LAZY = {"Fleet": "build", "build_fleet": "build", "build_missions": "build", "options_from_plan": "build",
         "schedule": "build", "validate": "build", "Flight": "timeline", "Options": "timeline",
         "Separation": "timeline"}


def __getattr__(name: str):
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'convoy_mav.missions' has no attribute {name!r}")
    return getattr(importlib.import_module(f"convoy_mav.missions.{mod}"), name)


__all__ = ["Fleet", "Flight", "Options", "Separation", "build_fleet", "build_missions", "options_from_plan",
           "schedule", "validate"]
