"""Does each vehicle stand where the plan launches it, facing the runway heading? (upload, start)

ArduPlane climbs out on the heading it faces when the take-off begins (NAV_TAKEOFF's position is
ignored), so an aircraft lined up on another heading than planned flies another first leg: on
ArduPlane SITL six aircraft launched north for a plan that lined each up on its own heading
entered 0.9-19.4 s apart for a planned 10.2 (81 % covered). A vehicle standing away from its
launch point starts every leg from elsewhere (fake vehicles 200 m off: entries -26 ... +15 s).
plan.json `crew` (export.crew_brief) states where, which heading and the tolerances; a vehicle
on the ground outside them is refused, one line each, naming the command that plans again from
where the vehicles stand. Airborne vehicles are not judged (their launch is over).
"""

from __future__ import annotations

import math
import time

from convoy_mav.geo import distance_m

REPLAN_HINT = ("line it up as the plan says, or plan again from where the vehicles stand: "
               "`convoy-mav plan SCENARIO --connect URL ... --out DIR`")


def heading_error_deg(a_deg: float, b_deg: float) -> float:
    """Smallest angle between two compass headings (degrees, 0..180)."""
    return abs((float(a_deg) - float(b_deg) + 180.0) % 360.0 - 180.0)


def crew_launch(plan_doc: dict, name: str) -> dict | None:
    """The aircraft's launch entry of plan.json `crew` (None: a plan without a crew brief)."""
    crew = plan_doc.get("crew") or {}
    for row in crew.get("launch") or []:
        if row.get("name") == name:
            return row
    return None


def stand_problems(plan_doc: dict, name: str, sysid: int, *, home: tuple[float, float] | None,
                   heading_deg: float | None) -> list[str]:
    """Why this vehicle, on the ground, does not stand as the plan's crew brief says (one phrase
    each, prefixed with the aircraft). Unknown home or heading is not judged here."""
    crew = plan_doc.get("crew") or {}
    row = crew_launch(plan_doc, name)
    if row is None:
        return []
    out = []
    who = f"{name} (sysid {sysid})"
    tol_m = float(crew.get("position_tolerance_m") or 0.0)
    if home is not None and tol_m > 0:
        d = distance_m(home[0], home[1], float(row["lat_deg"]), float(row["lon_deg"]))
        if d > tol_m:
            out.append(f"{who}: stands {d:.0f} m from its planned launch point {float(row['lat_deg']):.6f},"
                       f"{float(row['lon_deg']):.6f}; expected within {tol_m:g} m ({REPLAN_HINT})")
    tol_deg = float(crew.get("heading_tolerance_deg") or 0.0)
    want = crew.get("heading_deg")
    if heading_deg is not None and want is not None and tol_deg > 0:
        err = heading_error_deg(heading_deg, float(want))
        if err > tol_deg:
            out.append(f"{who}: faces {heading_deg % 360.0:.0f} deg, the plan launches it on {float(want):.0f} deg "
                       f"({err:.0f} deg off; expected within {tol_deg:g} deg) ({REPLAN_HINT})")
    return out


def read_stands(vehicles: dict[str, tuple], timeout_s: float = 3.0) -> dict[str, tuple]:
    """{name: (link, sysid, compid)} -> {name: ((home lat, lon) | None, heading deg | None)}: each
    vehicle's HOME_POSITION and ATTITUDE, asked for with MAV_CMD_REQUEST_MESSAGE (512) where none
    has come yet, all at once; what has not come within timeout_s is None (not judged)."""
    deadline = time.monotonic() + timeout_s
    got: dict[str, list] = {n: [None, None] for n in vehicles}
    last = -1.0
    while True:
        for n, (link, sid, _c) in vehicles.items():
            h = link.latest(sid, "HOME_POSITION")
            if h is not None:
                got[n][0] = (h.latitude / 1e7, h.longitude / 1e7)
            a = link.latest(sid, "ATTITUDE", max_age_s=2.0)
            if a is not None:
                got[n][1] = math.degrees(float(a.yaw)) % 360.0
        missing = [n for n, g in got.items() if g[0] is None or g[1] is None]
        if not missing or time.monotonic() >= deadline:
            break
        if time.monotonic() - last > 0.5:
            last = time.monotonic()
            for n in missing:
                link, sid, comp = vehicles[n]
                for msg_id, have in ((242, got[n][0]), (30, got[n][1])):
                    if have is None:
                        link.send(lambda mav, s=sid, c=comp, m=msg_id: mav.command_long_send(
                            s, c, 512, 0, m, 0, 0, 0, 0, 0, 0))
        time.sleep(0.05)
    return {n: (g[0], g[1]) for n, g in got.items()}


def read_heading_deg(link, sysid: int, compid: int, timeout_s: float = 3.0) -> float | None:
    """The vehicle's heading (compass degrees) from ATTITUDE yaw, asked for with
    MAV_CMD_REQUEST_MESSAGE (512) when none has come yet; None if none comes within timeout_s."""
    att = link.latest(sysid, "ATTITUDE", max_age_s=2.0)
    deadline = time.monotonic() + timeout_s
    last = -1.0
    while att is None and time.monotonic() < deadline:
        if time.monotonic() - last > 0.5:
            last = time.monotonic()
            link.send(lambda mav: mav.command_long_send(sysid, compid, 512, 0, 30, 0, 0, 0, 0, 0, 0))
        time.sleep(0.05)
        att = link.latest(sysid, "ATTITUDE", max_age_s=2.0)
    if att is None:
        return None
    return math.degrees(float(att.yaw)) % 360.0
