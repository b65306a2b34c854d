"""What the vehicles say about the launch, in one session: where each stands (HOME_POSITION), the
heading it faces on the ground (ATTITUDE), and what decides the circle it will fly
(link.vehicle_params), for `convoy-mav plan SCENARIO --connect URL ...`: the plan is then made
for the launch as it is, never for a line-up only the plan knows.

The plan launches every aircraft from one point on one runway heading (one launcher, one
crew): the vehicles must stand within the crew brief's position tolerance of each other and
face one heading within its heading tolerance, else the survey says which one does not.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from convoy_mav.errors import LinkError
from convoy_mav.geo import distance_m
from convoy_mav.link.launch_check import heading_error_deg, read_stands


@dataclass(frozen=True)
class Stand:
    name: str
    sysid: int
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    heading_deg: float | None


def survey_vehicles(endpoints: list[str], aircraft: list[tuple[str, int, str]], *, timeout_s: float = 60.0,
                    out=None) -> tuple[dict[str, Stand], dict]:
    """aircraft: (name, sysid, autopilot) each. Waits until every vehicle is ready to arm (fix,
    home, pre-arm; one line per vehicle on `out`), then reads its stand and loiter facts.
    Returns ({name: Stand}, {name: LoiterFacts})."""
    from convoy_mav.link.connection import GroundStation
    from convoy_mav.link.ready import wait_ready
    from convoy_mav.link.vehicle_params import loiter_facts

    with GroundStation(endpoints) as gs:
        found = gs.require([sid for _n, sid, _a in aircraft], timeout_s=min(30.0, timeout_s))
        vehicles = {n: (found[sid][0], sid, found[sid][1].compid) for n, sid, _a in aircraft}
        wait_ready(vehicles, timeout_s=timeout_s, out=out)
        stands = read_stands(vehicles)
        out_stands = {}
        for n, sid, _a in aircraft:
            home = found[sid][0].latest(sid, "HOME_POSITION")
            if home is None:
                raise LinkError(f"{n} (sysid {sid}): no HOME_POSITION; expected one from a vehicle ready to arm")
            out_stands[n] = Stand(n, sid, home.latitude / 1e7, home.longitude / 1e7, home.altitude / 1000.0,
                                  stands[n][1])
        facts = {n: loiter_facts(n, found[sid][0], sid, found[sid][1].compid, ap) for n, sid, ap in aircraft}
    return out_stands, facts


def launch_from_stands(stands: dict[str, Stand], *, position_tolerance_m: float,
                       heading_tolerance_deg: float) -> tuple[float, float, float, float | None]:
    """One launch point (the mean of where the vehicles stand) and one runway heading (their mean
    heading), or LinkError naming each vehicle that stands or faces apart (one reason each)."""
    if not stands:
        raise LinkError("no vehicles surveyed; expected one --connect per vehicle or link")
    rows = list(stands.values())
    lat = sum(s.lat_deg for s in rows) / len(rows)
    lon = sum(s.lon_deg for s in rows) / len(rows)
    alt = sum(s.alt_amsl_m for s in rows) / len(rows)
    heads = [s.heading_deg for s in rows if s.heading_deg is not None]
    heading = None
    if heads:
        heading = math.degrees(math.atan2(sum(math.sin(math.radians(h)) for h in heads),
                                          sum(math.cos(math.radians(h)) for h in heads))) % 360.0
    why = []
    for s in rows:
        d = distance_m(s.lat_deg, s.lon_deg, lat, lon)
        if d > position_tolerance_m:
            why.append(f"{s.name} (sysid {s.sysid}): stands {d:.0f} m from the others' launch point "
                       f"{lat:.6f},{lon:.6f}; expected within {position_tolerance_m:g} m (one launcher)")
        if heading is not None and s.heading_deg is not None:
            e = heading_error_deg(s.heading_deg, heading)
            if e > heading_tolerance_deg:
                why.append(f"{s.name} (sysid {s.sysid}): faces {s.heading_deg:.0f} deg, the others "
                           f"{heading:.0f} deg; expected one runway heading within {heading_tolerance_deg:g} deg")
    if why:
        raise LinkError("the vehicles do not stand as one crew launches them", reasons=why)
    return lat, lon, alt, heading


def scenario_with_launch(scenario, lat_deg: float, lon_deg: float, alt_amsl_m: float, heading_deg: float | None):
    """The scenario launched where the vehicles stand, on the heading they face (whole degrees:
    a runway heading, not the compass's noise)."""
    la = dataclasses.replace(scenario.launch, lat_deg=lat_deg, lon_deg=lon_deg, alt_amsl_m=alt_amsl_m, given=True,
                             heading_deg=float(round(heading_deg)) % 360.0 if heading_deg is not None
                             else scenario.launch.heading_deg)
    sc = dataclasses.replace(scenario, launch=la)
    from convoy_mav.scenario import GROUND_GIVEN, GROUND_VEHICLES

    if getattr(scenario.convoy, "ground_from", GROUND_GIVEN) != GROUND_GIVEN:
        # the convoy's ground was not given: it is the launch ground, which the vehicles say
        sc = dataclasses.replace(sc, convoy=dataclasses.replace(sc.convoy, ground_alt_m=alt_amsl_m,
                                                               ground_from=GROUND_VEHICLES))
    return sc
