"""The paper's maths, in the paper's frame (pure functions, no I/O, no lat/lon).

Origin at the convoy centroid, x east, y north, heading theta counter-clockwise from +x in
radians, lengths in metres, unit speed unless a speed is given (then times are seconds).

Single UAV (section III): optimal_dwell, global_optimum_dwell, optimal_entry_states.
Fleet (section IV): fleet_size, fleet_sizing, coverage, protection_circles, radius_margin.
Operating parameters: turn_radius_m, footprint_radius_m. Wind: CircleTrack, chord_timing.
"""

from convoy_mav.planner.circles import (
    DIRECTIONS,
    LAYOUTS,
    ProtectionCircles,
    RadiusMargin,
    Slot,
    protection_circles,
    radius_margin,
)
from convoy_mav.planner.dubins import (
    DwellResult,
    State,
    check_entry,
    global_optimum_dwell,
    is_optimal_entry,
    optimal_dwell,
    optimal_entry_states,
)
from convoy_mav.planner.fleet import (
    Coverage,
    FleetSizing,
    coverage,
    fleet_size,
    fleet_sizing,
    fleet_sizing_times,
)
from convoy_mav.planner.physics import (
    G_MPS2,
    compass_deg_from_theta,
    footprint_radius_m,
    theta_from_compass_deg,
    turn_radius_m,
)
from convoy_mav.planner.wind import (
    ChordTiming,
    CircleTrack,
    chord_half_angle,
    chord_timing,
    groundspeed_mps,
    upwind_gamma,
    wind_vector_mps,
)

__all__ = [
    "DIRECTIONS", "LAYOUTS", "G_MPS2",
    "State", "DwellResult", "optimal_dwell", "check_entry", "global_optimum_dwell",
    "optimal_entry_states", "is_optimal_entry",
    "FleetSizing", "Coverage", "fleet_size", "fleet_sizing", "fleet_sizing_times", "coverage",
    "Slot", "ProtectionCircles", "RadiusMargin", "protection_circles", "radius_margin",
    "turn_radius_m", "footprint_radius_m", "compass_deg_from_theta", "theta_from_compass_deg",
    "CircleTrack", "ChordTiming", "chord_timing", "chord_half_angle", "groundspeed_mps",
    "upwind_gamma", "wind_vector_mps",
]
