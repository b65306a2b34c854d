"""Missions: a Plan turned into each aircraft's MAVLink mission items, in its autopilot's dialect.

    from convoy_mav.missions import build_missions
    fleet, missions, seqs = build_missions(plan)          # {name: [MissionItem, ...]}

`timeline` lays out and times each flight (pure geometry, the plan's wind), `build` picks the
join times, transit layers and checks, `ardupilot` / `px4` write the items and know what each
autopilot refuses. Files are written by convoy_mav.export and convoy_mav.formats.
"""

from convoy_mav.missions.build import Fleet, build_fleet, build_missions, options_from_plan, schedule, validate
from convoy_mav.missions.timeline import Flight, Options, Separation

__all__ = ["Fleet", "Flight", "Options", "Separation", "build_fleet", "build_missions", "options_from_plan",
           "schedule", "validate"]
