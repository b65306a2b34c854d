"""What the vehicles say about how they will fly a loiter: the parameters and the field elevation
that decide the flown circle (planner.loiter), read over MAVLink before anything is uploaded.

ArduPlane: NAVL1_LIM_BANK (0: the radius is scaled by EAS2TAS^2), NAVL1_PERIOD (how wide L1
settles), ROLL_LIMIT_DEG and RLL2SRV_TCONST (where the circle lies in wind, planner.l1; read when
the firmware has them), and the home altitude above sea level (EAS2TAS comes from the barometer
plus the EKF origin's field elevation). ArduPilot's SITL is recognised by its SIM_SPEEDUP parameter: its
simulated pitot divides by EAS2TAS twice (SIM_Aircraft::update_eas_airspeed and
SITL_State::_update_airspeed), so its aircraft fly EAS * EAS2TAS^2, and its world is ArduPilot's
flat sphere, not WGS-84 (geo "ardupilot"); the project's fake vehicles say the same with
SIM_PITOT_SITL and SIM_EARTH_SITL. PX4 flies the commanded circle; nothing is read.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from convoy_mav.link.errors import PrecheckError

ARDUPILOT_PARAMS = ("NAVL1_LIM_BANK", "NAVL1_PERIOD")


@dataclass(frozen=True)
class LoiterFacts:
    name: str
    sysid: int
    autopilot: str                  # "ardupilot" | "px4"
    navl1_lim_bank_deg: float | None
    navl1_period_s: float | None
    home_alt_amsl_m: float | None
    sitl_pitot: bool
    roll_limit_deg: float | None = None
    roll_tau_s: float | None = None
    sitl_earth: bool = False        # ArduPilot SITL: its world is ArduPilot's flat sphere (geo)

    def as_dict(self) -> dict:
        return {"sysid": self.sysid, "autopilot": self.autopilot, "NAVL1_LIM_BANK": self.navl1_lim_bank_deg,
                "NAVL1_PERIOD": self.navl1_period_s, "ROLL_LIMIT_DEG": self.roll_limit_deg,
                "RLL2SRV_TCONST": self.roll_tau_s, "home_alt_amsl_m": self.home_alt_amsl_m,
                "sitl_pitot": self.sitl_pitot, "sitl_earth": self.sitl_earth}


def read_params(link, sysid: int, compid: int, names: tuple[str, ...], *, timeout_s: float = 5.0,
                retry_s: float = 0.5, optional: tuple[str, ...] = ()) -> dict[str, float | None]:
    """PARAM_REQUEST_READ each name until its PARAM_VALUE comes. A name in `optional` that the
    vehicle does not answer for is None; any other raises PrecheckError naming it."""
    want = set(names) | set(optional)
    got: dict[str, float | None] = {}
    deadline = time.monotonic() + timeout_s
    with link.subscribe(sysid, None, ("PARAM_VALUE",)) as box:
        last = 0.0
        while want - set(got):
            now = time.monotonic()
            if now >= deadline:
                break
            if now - last >= retry_s:
                last = now
                for n in sorted(want - set(got)):
                    link.send(lambda mav, n=n: mav.param_request_read_send(sysid, compid, n.encode(), -1))
            msg = box.get(timeout_s=0.05)
            if msg is None:
                continue
            pid = msg.param_id.decode() if isinstance(msg.param_id, bytes) else str(msg.param_id)
            pid = pid.rstrip("\x00")
            if pid in want:
                got[pid] = float(msg.param_value)
    missing = sorted(set(names) - set(got))
    if missing:
        raise PrecheckError(f"sysid {sysid}: parameter {missing[0]} not read within {timeout_s:g} s; "
                            "expected a PARAM_VALUE")
    for n in optional:
        got.setdefault(n, None)
    return got


def loiter_facts(name: str, link, sysid: int, compid: int, autopilot: str, *,
                 timeout_s: float = 5.0) -> LoiterFacts:
    """The loiter-deciding facts of one vehicle (HOME_POSITION must already have been heard)."""
    home = link.latest(sysid, "HOME_POSITION")
    home_alt = home.altitude / 1000.0 if home is not None else None
    if autopilot != "ardupilot":
        return LoiterFacts(name, sysid, autopilot, None, None, home_alt, False)
    p = read_params(link, sysid, compid, ARDUPILOT_PARAMS, timeout_s=timeout_s, optional=OPTIONAL_PARAMS)
    return facts_from(name, sysid, autopilot, p, home_alt)


OPTIONAL_PARAMS = ("SIM_SPEEDUP", "SIM_PITOT_SITL", "SIM_EARTH_SITL", "ROLL_LIMIT_DEG", "RLL2SRV_TCONST")


def facts_from(name: str, sysid: int, autopilot: str, p: dict, home_alt: float | None) -> LoiterFacts:
    """LoiterFacts from read parameters (ARDUPILOT_PARAMS + OPTIONAL_PARAMS)."""
    if autopilot != "ardupilot":
        return LoiterFacts(name, sysid, autopilot, None, None, home_alt, False)
    own_sitl = p.get("SIM_SPEEDUP") is not None and p.get("SIM_PITOT_SITL") is None   # ArduPilot's own SITL
    # the project's fake vehicle says which artifacts it reproduces; ArduPilot's SITL has both
    sitl = bool(p["SIM_PITOT_SITL"]) if p.get("SIM_PITOT_SITL") is not None else own_sitl
    earth = bool(p["SIM_EARTH_SITL"]) if p.get("SIM_EARTH_SITL") is not None else own_sitl
    return LoiterFacts(name, sysid, autopilot, p["NAVL1_LIM_BANK"], p["NAVL1_PERIOD"], home_alt, sitl,
                       roll_limit_deg=p.get("ROLL_LIMIT_DEG"), roll_tau_s=p.get("RLL2SRV_TCONST"),
                       sitl_earth=earth)


OFFER = ("plan again with the vehicle's values in the scenario ([autopilot] / launch.alt_amsl_m), or "
         "set the parameter on the vehicle (e.g. MAVProxy `param set NAME VALUE`); --no-param-check uploads anyway")


def mismatches(plan_doc: dict, facts: LoiterFacts, *, alt_tol_m: float = 10.0) -> list[str]:
    """What the plan assumed that this vehicle contradicts (one phrase each)."""
    out = []
    if facts.autopilot != "ardupilot":
        return out
    for key, pname, val, unit in (("navl1_lim_bank_deg", "NAVL1_LIM_BANK", facts.navl1_lim_bank_deg, "deg"),
                                  ("navl1_period_s", "NAVL1_PERIOD", facts.navl1_period_s, "s"),
                                  ("roll_limit_deg", "ROLL_LIMIT_DEG", facts.roll_limit_deg, "deg"),
                                  ("roll_time_constant_s", "RLL2SRV_TCONST", facts.roll_tau_s, "s")):
        planned = plan_doc.get(key)
        if planned is not None and val is not None and abs(float(planned) - val) > 1e-3:
            out.append(f"{pname} is {val:g} {unit} on the vehicle, the plan assumed {float(planned):g} "
                       f"(scenario [autopilot] {key})")
    la = plan_doc.get("launch_alt_amsl_m")
    if la is not None and facts.home_alt_amsl_m is not None and abs(float(la) - facts.home_alt_amsl_m) > alt_tol_m:
        out.append(f"home is {facts.home_alt_amsl_m:.0f} m above sea level, the plan assumed "
                   f"{float(la):.0f} m (scenario launch.alt_amsl_m)")
    sp = plan_doc.get("sitl_pitot")
    if sp is not None and bool(sp) != facts.sitl_pitot:
        out.append(f"the vehicle is {'an ArduPilot SITL (pitot artifact)' if facts.sitl_pitot else 'not an ArduPilot SITL'}, "
                   f"the plan assumed the opposite (scenario [autopilot] sitl_pitot)")
    se = plan_doc.get("sitl_earth")
    if se is not None and bool(se) != facts.sitl_earth:
        world = "in ArduPilot SITL's spherical world" if facts.sitl_earth else "on the real (WGS-84) earth"
        laid = "on ArduPilot SITL's sphere" if se else "on WGS-84"
        out.append(f"the vehicle flies {world}, the plan was laid out {laid} (scenario [autopilot] sitl_earth)")
    return out
