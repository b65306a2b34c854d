"""The way home: each aircraft's landing route after its protection circle (both dialects).

Geometry (ENU metres about the plan's origin, altitudes relative to home):
- the landing runs along the take-off heading into the launch point (the runway the crew
  launched on), on one glide slope LAND_GLIDE_DEG: PX4 accepts a landing no steeper than
  FW_LND_ANG + 0.1 deg (5 deg by default; navigator/MissionFeasibility/FeasibilityChecker.cpp),
  ArduPlane flies the slope from the previous waypoint's altitude to the NAV_LAND point
  (AP_Landing_Slope: the slope is (prev_WP alt - land alt) / distance) and sets no limit of its
  own, so the same slope is used for both;
- each aircraft has its own home layer: circle altitude + (index + 1) x the plan's vertical
  layer step (vertical_step_m: [plan] min_vertical_separation_m + 2 x altitude_tolerance_m,
  40 m by default): distinct for every aircraft;
- "leave": just outside its circle (LEAVE_OUT_M) on the side of its entry point, at the circle's
  altitude, with an acceptance radius of LEAVE_ACCEPT_M: reached at once from the circle, so the
  next leg starts there whatever line the autopilot took the previous one from (ArduPlane
  set_next_WP: prev_WP_loc = the loiter's centre; the fake: the last waypoint) and runs radially
  outward, never back across the shared circle;
- "transit": further out on the same bearing (TRANSIT_OUT_MIN_M or a radius), at its layer; "entry": on the extended runway centreline where the glide slope passes its layer
  (layer / tan(glide) behind the touchdown), at its layer; "approach": the final approach fix,
  LAND_APPROACH_ALT_M on the same glide slope; "touchdown": the launch point.
So no two routes share an altitude until each is on the one glide path, where the aircraft
follow each other at the crew's interval (convoy_mav.control.land sends them one at a time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

LAND_GLIDE_DEG = 4.0            # a degree inside PX4's FW_LND_ANG default (5 deg)
LAND_APPROACH_ALT_M = 30.0      # final approach fix, metres above home
VERTICAL_STEP_DEFAULT_M = 30.0  # [plan] min_vertical_separation_m default (scenario.py)
ALTITUDE_TOLERANCE_DEFAULT_M = 5.0  # [plan] altitude_tolerance_m default (scenario.py)
TRANSIT_OUT_MIN_M = 150.0       # the transit point lies at least this far outside the circle
LEAVE_OUT_M = 20.0              # the leave point: this far outside the circle
LEAVE_ACCEPT_M = 80.0           # its acceptance radius (ArduPlane p2, whole metres; PX4 p2)


@dataclass(frozen=True)
class LandingRoute:
    layer_m: float                          # this aircraft's home layer, m above home
    leave: tuple[float, float]
    transit: tuple[float, float]
    entry: tuple[float, float]
    approach: tuple[float, float]
    touchdown: tuple[float, float]


def vertical_step_m(plan) -> float:
    """Height between two aircraft's own layers (holds, the way home), metres: [plan]
    min_vertical_separation_m + 2 x altitude_tolerance_m, so that two aircraft each straying the
    tolerance from their layer are still the minimum apart."""
    sc = getattr(plan, "scenario", None)
    pl = getattr(sc, "plan", None) if sc is not None else None
    v = getattr(pl, "min_vertical_separation_m", None) if pl is not None else None
    tol = getattr(pl, "altitude_tolerance_m", None) if pl is not None else None
    return (float(v) if v else VERTICAL_STEP_DEFAULT_M) + 2.0 * float(tol if tol is not None else ALTITUDE_TOLERANCE_DEFAULT_M)


def home_layer_m(plan, f) -> float:
    """This aircraft's way-home layer, m above home: its index + 1 steps above the plan's circle
    altitude (a PX4 crew launch flies its circle on its hold layer, missions.build.circle_alt_m:
    one step above that)."""
    base = next((ap.altitude_m for ap in getattr(plan, "aircraft", ()) if ap.name == f.name), f.circle_alt_m)
    return base + (f.index + 1) * vertical_step_m(plan)


def landing_route(plan, f) -> LandingRoute:
    hdg = math.radians(f.takeoff_heading_deg)
    ue, un = math.sin(hdg), math.cos(hdg)            # the runway heading, a unit vector
    le, ln = f.launch
    tan_g = math.tan(math.radians(LAND_GLIDE_DEG))
    layer = home_layer_m(plan, f)
    d_app = LAND_APPROACH_ALT_M / tan_g
    d_entry = max(layer / tan_g, d_app + 1.0)
    approach = (le - d_app * ue, ln - d_app * un)
    entry = (le - d_entry * ue, ln - d_entry * un)
    ce, cn = f.circle_center
    de, dn = entry[0] - ce, entry[1] - cn
    d = math.hypot(de, dn)
    out = f.circle_radius_m + max(TRANSIT_OUT_MIN_M, f.circle_radius_m)
    transit = entry if d <= out else (ce + de / d * out, cn + dn / d * out)
    k = (f.circle_radius_m + LEAVE_OUT_M) / d if d > 0 else 0.0
    leave = (ce + de * k, cn + dn * k)
    return LandingRoute(layer, leave, transit, entry, approach, (le, ln))
