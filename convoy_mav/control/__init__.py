"""In-flight control, between `link` (MAVLink primitives) and `dryrun`/`cli`.

Each unit works on plain numbers and recorded telemetry, without sockets:

- `schedule`: the start schedule and the planned angle on each circle (from plan.json).
- `circle`: the circle each aircraft really flies, fitted to its telemetry (GLOBAL_POSITION_INT).
- `correct`: when the flown circle is off the plan beyond a stated tolerance, the loiter item to
  command instead (radius rounded as the autopilot stores it, centre shifted).
- `phase`: phase keeping by time (fleet reference, airspeed commands), about the flown centre
  and at the lap actually flown.
- `fleet`: `start_fleet`, the orchestrator that runs them against the vehicles through `link`.

`link` never imports this package.
"""
