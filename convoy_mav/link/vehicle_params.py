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

import math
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
    rtl_autoland: float | None = None   # ArduPlane RTL_AUTOLAND (0: a DO_LAND_START mission is refused at arming)

    def as_dict(self) -> dict:
        return {"sysid": self.sysid, "autopilot": self.autopilot, "NAVL1_LIM_BANK": self.navl1_lim_bank_deg,
                "NAVL1_PERIOD": self.navl1_period_s, "ROLL_LIMIT_DEG": self.roll_limit_deg,
                "RLL2SRV_TCONST": self.roll_tau_s, "home_alt_amsl_m": self.home_alt_amsl_m,
                "sitl_pitot": self.sitl_pitot, "sitl_earth": self.sitl_earth, "RTL_AUTOLAND": self.rtl_autoland}


# Reading parameters (read_params). ArduPilot answers PARAM_REQUEST_READ of a name it does not
# have with nothing at all (libraries/GCS_MAVLink/GCS_Param.cpp: param_io_timer returns when
# AP_Param::find gives nullptr), and drops a request while 20 are pending (handle_param_request_read),
# so "absent" can only be told from silence. Every name is asked at once; the answers that come
# give the link's round trip; a name still silent GRACE_RTT_FACTOR round trips later (at least
# GRACE_MIN_S) is asked again together with the names the vehicle did answer (the witnesses,
# asked last). ArduPilot serves its queue in order and a link keeps it, so a round is over as
# soon as its witnesses are back (the first batch ends with its first name again for that), or
# after the grace. A round in which at least half of the witnesses were answered and the name was
# not is evidence that the vehicle lacks it; the witnesses' own losses measure the link. After
# rounds_needed such rounds (ROUNDS_MIN on a clean link, more when answers are being lost) an
# optional name is taken as absent, and a required one is an error naming it. A round in which
# nothing came back (the link, not the vehicle) is no evidence: it is retried until timeout_s.
GRACE_MIN_S = 0.1           # seconds: the least wait past a request before its silence counts
GRACE_RTT_FACTOR = 3.0      # a silence counts after this many of the link's round trips
FIRST_RETRY_S = 0.5         # seconds: the whole batch again while nothing has answered
ROUNDS_MIN = 3              # witnessed silent rounds before a name is absent (clean link)
ROUNDS_MAX = 16             # ... and at most this many however lossy the link looks
WRONG_ABSENT_P = 1e-4       # accepted chance of calling a parameter absent that the vehicle has


@dataclass
class _Round:
    t_sent_s: float                 # monotonic
    names: tuple[str, ...]          # asked for the first time or again
    witnesses: tuple[str, ...]      # asked last: answered names (the first batch: its first name again)
    t_closed_s: float | None = None


@dataclass
class ParamReadStats:
    """How a read_params went (for tests and the benchmark)."""

    elapsed_s: float = 0.0
    rounds: int = 0
    requests: int = 0
    round_trip_s: float | None = None   # the slowest first-request answer: the link's round trip
    grace_s: float | None = None
    absent: tuple[str, ...] = ()


def rounds_needed(misses: int, trials: int) -> int:
    """Witnessed silent rounds before a name is taken as absent, from the requests for names the
    vehicle has that went unanswered (misses of trials): enough that a present parameter is
    silent that often by loss alone with probability WRONG_ABSENT_P at most."""
    q = (misses + 0.5) / (trials + 1.0)       # a loss estimate that is never 0 from few trials
    if misses:
        # losses seen: take the loss one standard error worse than measured (a few dozen
        # trials measure it roughly; too few rounds would call present parameters absent)
        q = min(1.0, q + math.sqrt(q * (1.0 - q) / (trials + 1.0)))
    if q >= 1.0:
        return ROUNDS_MAX
    return max(ROUNDS_MIN, min(ROUNDS_MAX, math.ceil(math.log(WRONG_ABSENT_P) / math.log(q))))


def read_params(link, sysid: int, compid: int, names: tuple[str, ...], *, timeout_s: float = 5.0,
                optional: tuple[str, ...] = (), stats: ParamReadStats | None = None) -> dict[str, float | None]:
    """PARAM_REQUEST_READ of every name at once; see the notes above. A name in `optional` that the
    vehicle lacks is None; a required one it lacks, or that is not read within `timeout_s`
    seconds, raises PrecheckError naming it."""
    want = tuple(dict.fromkeys((*names, *optional)))
    required = set(names)
    got: dict[str, float | None] = {}
    answers: dict[str, list[float]] = {}     # name -> monotonic times its PARAM_VALUEs came
    first_sent: dict[str, float] = {}
    sends: dict[str, int] = {}
    silent: dict[str, int] = {n: 0 for n in want}   # witnessed rounds without its answer
    absent: list[str] = []
    rounds: list[_Round] = []
    rtt: float | None = None
    rtt_retried: float | None = None        # only answers to repeated requests: a lower bound
    last_sent: dict[str, float] = {}
    t0 = time.monotonic()
    deadline = t0 + timeout_s

    def ask(round_names: tuple[str, ...], witnesses: tuple[str, ...], now: float) -> None:
        for n in (*round_names, *witnesses):
            first_sent.setdefault(n, now)
            last_sent[n] = now
            sends[n] = sends.get(n, 0) + 1
            link.send(lambda mav, n=n: mav.param_request_read_send(sysid, compid, n.encode(), -1))
        rounds.append(_Round(now, round_names, witnesses))

    def answers_in(n: str, r: _Round) -> int:
        return sum(r.t_sent_s <= t <= (r.t_closed_s or math.inf) for t in answers.get(n, ()))

    def answered_in(n: str, r: _Round) -> bool:
        return answers_in(n, r) > 0

    def grace() -> float:
        t = rtt if rtt is not None else rtt_retried
        return FIRST_RETRY_S if t is None else max(GRACE_MIN_S, GRACE_RTT_FACTOR * t)

    def pending() -> tuple[str, ...]:
        return tuple(n for n in want if n not in got and n not in absent)

    with link.subscribe(sysid, None, ("PARAM_VALUE",)) as box:
        # the first batch ends with its first name again: when that answer is back, every name
        # the vehicle has was answered before it (or lost)
        ask(want, want[:1], t0)
        while pending():
            now = time.monotonic()
            if now >= deadline:
                break
            r = rounds[-1]
            close_at = r.t_sent_s + grace()
            msg = box.get(timeout_s=max(0.0, min(close_at, deadline) - now))
            now = time.monotonic()
            while msg is not None:
                pid = msg.param_id.decode() if isinstance(msg.param_id, bytes) else str(msg.param_id)
                pid = pid.rstrip("\x00")
                if pid in silent:
                    answers.setdefault(pid, []).append(now)
                    if pid not in got:
                        got[pid] = float(msg.param_value)
                        if sends.get(pid) == 1:          # Karn: only an unambiguous answer times the link
                            rtt = max(rtt or 0.0, now - first_sent[pid])
                        elif rtt is None:                # none yet: time it from its latest request
                            rtt_retried = max(rtt_retried or 0.0, now - last_sent[pid])
                msg = box.get(timeout_s=0.0)
            # a round is over when its grace has passed, or when every witness (asked last) has
            # been answered as often as it was asked in it: the names asked ahead of them were
            # answered before them or not at all (ArduPilot serves its queue in order, and a link
            # keeps it)
            order = (*r.names, *r.witnesses)
            done = all(answers_in(n, r) >= order.count(n) for n in r.witnesses)
            if now < r.t_sent_s + grace() and not done:
                continue
            # the round is over: what did its silence say?
            r.t_closed_s = now
            # witnessed: the vehicle answered in it, at least half of the witnesses (a single
            # answer may be a late one to an earlier round's request, which says nothing of this one)
            heard = order if len(rounds) == 1 else r.witnesses
            witnessed = 2 * sum(answered_in(n, r) for n in set(heard)) >= len(set(heard))
            if witnessed:
                for n in r.names:
                    if n not in got:
                        silent[n] += 1
            trials = misses = 0
            for q in rounds:
                if q.t_closed_s is None:
                    continue
                for n in (*q.names, *q.witnesses):
                    if n in got:
                        trials += 1
                        misses += not answered_in(n, q)
            need = rounds_needed(misses, trials)
            for n in pending():
                if silent[n] >= need:
                    absent.append(n)
            left = pending()
            if not left:
                break
            ask(left, tuple(n for n in want if n in got), now)
    if stats is not None:
        stats.elapsed_s = time.monotonic() - t0
        stats.rounds = len(rounds)
        stats.requests = sum(sends.values())
        stats.round_trip_s = rtt
        stats.grace_s = grace() if (rtt or rtt_retried) is not None else None
        stats.absent = tuple(absent)
    lacking = [n for n in want if n in required and n in absent]
    if lacking:
        n = lacking[0]
        raise PrecheckError(f"sysid {sysid}: parameter {n} not read: the vehicle answered for others but not for "
                            f"it in {silent[n]} requests ({time.monotonic() - t0:.1f} s); expected a PARAM_VALUE "
                            f"(this firmware may not have it)")
    missing = [n for n in want if n in required and n not in got]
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


OPTIONAL_PARAMS = ("SIM_SPEEDUP", "SIM_PITOT_SITL", "SIM_EARTH_SITL", "ROLL_LIMIT_DEG", "RLL2SRV_TCONST",
                   "RTL_AUTOLAND")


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
                       sitl_earth=earth, rtl_autoland=p.get("RTL_AUTOLAND"))


OFFER = ("plan again with the vehicle's values in the scenario ([autopilot] / launch.alt_amsl_m), or "
         "set the parameter on the vehicle (e.g. MAVProxy `param set NAME VALUE`); --no-param-check uploads anyway")


def arming_problems(plan_doc: dict, facts: LoiterFacts) -> list[str]:
    """What would make this vehicle refuse to arm with the plan's mission, which no new plan
    mends: ArduPlane refuses a mission holding a DO_LAND_START while RTL_AUTOLAND is 0 (its
    default): "PreArm: DO_LAND_START set and RTL_AUTOLAND disabled" (AP_Arming_Plane::mission_checks)."""
    if facts.autopilot != "ardupilot" or facts.rtl_autoland is None or facts.rtl_autoland != 0:
        return []
    lands = any(it.get("role") in ("land_start", "land_approach", "land")
                for ac in plan_doc.get("aircraft") or [] for it in (ac.get("timeline") or {}).get("items") or [])
    if not lands:
        return []
    return ["RTL_AUTOLAND is 0 on the vehicle: ArduPlane refuses to arm a mission holding the landing "
            "sequence's DO_LAND_START (\"PreArm: DO_LAND_START set and RTL_AUTOLAND disabled\"); set "
            "RTL_AUTOLAND 2 (e.g. MAVProxy `param set RTL_AUTOLAND 2`)"]


def mismatches(plan_doc: dict, facts: LoiterFacts, *, alt_tol_m: float = 10.0) -> list[str]:
    """What the plan assumed that this vehicle contradicts (one phrase each)."""
    out = []
    if facts.autopilot != "ardupilot":
        return out
    out += arming_problems(plan_doc, facts)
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
