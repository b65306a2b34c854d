"""Scenario files: TOML in, validated frozen dataclasses with units out.

A scenario says what operators know: where the convoy is, what the camera sees, what the aircraft
fly, the wind, and planning preferences. Every bad value raises ScenarioError(field, message)
with the dotted key, the bad value and what was expected. No planning decisions are made here.

    [convoy]   lat_deg, lon_deg, ground_alt_m (AMSL, optional: the launch ground, i.e.
               launch.alt_amsl_m, else 0 m; said in the plan as convoy_ground_from)
    [sensor]   radius_m  or  fov_deg (full cone angle of a nadir camera, uses aircraft.altitude_m)
    [aircraft] count, airspeed_mps (true airspeed: times over the ground follow TAS, and ArduPlane
               SITL at 684 m flew AIRSPEED_CRUISE 22 m/s, an EAS, as about 23.5 m/s TAS),
               max_bank_deg and/or turn_radius_m, altitude_m (above ground),
               autopilot = "ardupilot" | "px4", sysids, tracking_margin_m,
               min_airspeed_mps, max_airspeed_mps, takeoff, endurance_s (one battery)
    [wind]     speed_mps, from_deg (compass, where the wind blows from)          (optional)
    [plan]     layout, direction, min_separation_m, handoff_margin_s, layer_spacing_m,
               center_bearing_deg, flown_radius_error_m = [min, max],
               min_vertical_separation_m, altitude_tolerance_m, watch_s       (optional)
    [launch]   lat_deg, lon_deg, alt_amsl_m (take-off / home; default the convoy),
               heading_deg (compass launch heading of every aircraft; default: one the plan
               picks and states), interval_s (the crew's launch cadence),
               turnaround_s (landed -> ready again)                            (optional)
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from convoy_mav.errors import ScenarioError

AUTOPILOTS = ("ardupilot", "px4")
LAYOUTS = ("shared", "rotated")
DIRECTIONS = ("cw", "ccw")


# Where the convoy's ground altitude came from (ConvoySpec.ground_from, plan.json convoy_ground_from)
GROUND_GIVEN = "convoy.ground_alt_m"       # given in the scenario
GROUND_LAUNCH = "launch.alt_amsl_m"        # not given: the launch ground, as the scenario gives it
GROUND_DEFAULT = "default"                 # neither given: 0 m (the launch defaults to it too)
GROUND_VEHICLES = "vehicles' home"         # not given: the launch ground the vehicles report
                                           # (the dry run plans again with their home altitude)


def ground_note(ground_from: str) -> str:
    """How the convoy's ground was chosen, in words ("" when the scenario gave it)."""
    if ground_from == GROUND_LAUNCH:
        return "convoy.ground_alt_m not given: the launch ground (launch.alt_amsl_m)"
    if ground_from == GROUND_DEFAULT:
        return ("convoy.ground_alt_m not given: the launch ground; launch.alt_amsl_m not given either: 0 m, "
                "which `dryrun --connect` replaces with the vehicles' home")
    if ground_from == GROUND_VEHICLES:
        return "convoy.ground_alt_m not given: the launch ground, the vehicles' home altitude"
    return ""


@dataclass(frozen=True)
class ConvoySpec:
    lat_deg: float
    lon_deg: float
    ground_alt_m: float          # AMSL of the ground at the convoy
    ground_from: str = GROUND_GIVEN   # GROUND_*: given, or the launch ground when not


@dataclass(frozen=True)
class SensorSpec:
    radius_m: float | None       # given directly, or
    fov_deg: float | None        # nadir camera full field of view (with aircraft.altitude_m)


@dataclass(frozen=True)
class AircraftSpec:
    count: int
    airspeed_mps: float
    max_bank_deg: float | None
    turn_radius_m: float | None
    altitude_m: float            # above the convoy's ground
    autopilot: str
    sysids: tuple[int, ...]
    tracking_margin_m: float
    min_airspeed_mps: float | None
    max_airspeed_mps: float | None
    takeoff: bool
    endurance_s: float | None = None   # take-off to landing on one battery, reserve included


@dataclass(frozen=True)
class WindSpec:
    speed_mps: float
    from_deg: float              # compass, where the wind comes from


@dataclass(frozen=True)
class PlanSpec:
    layout: str
    direction: str
    min_separation_m: float
    handoff_margin_s: float
    layer_spacing_m: float
    center_bearing_deg: float | None          # compass bearing convoy -> circle centre
    flown_radius_error_m: tuple[float, float] | None
    # two aircraft are separated when horizontally >= min_separation_m OR vertically >= this
    min_vertical_separation_m: float = 30.0
    # metres an autopilot may stray from its commanded altitude: layers (holds, the way home) are
    # min_vertical_separation_m + 2x this apart, so two aircraft each this far off still keep the
    # minimum (ArduPlane SITL held two layers 26.4 m apart for a commanded 30 m in 6.5 m/s wind)
    altitude_tolerance_m: float = 5.0
    watch_s: float | None = None   # how long the convoy must be watched (with aircraft.endurance_s: reliefs)


@dataclass(frozen=True)
class AutopilotSpec:
    """How the autopilot flies loiters (planner.loiter): the parameters that decide it, as the
    vehicle has them (`dryrun --connect` reads them from the vehicles; `upload` checks them)."""

    navl1_lim_bank_deg: float = 0.0      # ArduPlane NAVL1_LIM_BANK (0: radius scaled by EAS2TAS^2)
    # ArduPlane NAVL1_PERIOD: 15 as in ArduPilot SITL's plane.parm, the fake vehicles and the
    # logged aircraft (shared/data/arduplane); the firmware default is 17 (upload checks it)
    navl1_period_s: float = 15.0
    compensate_radius: bool = True       # command the radius whose flown circle is the plan's
    radius_uncertainty_m: float = 3.0    # flown-radius model error allowed for (metres)
    speed_uncertainty: float = 0.08      # true-airspeed error allowed for (fraction)
    sitl_pitot: bool = False             # ArduPilot SITL's pitot artifact (TAS = EAS * EAS2TAS^2)
    # ArduPilot SITL's world is ArduPilot's flat sphere, not WGS-84 (convoy_mav.geo): lay the
    # missions out on it so that the SITL flies the plan's metres
    sitl_earth: bool = False
    # ArduPlane ROLL_LIMIT_DEG: the bank of the turn toward the staging circle after take-off,
    # which the missions' timeline flies (firmware default 45; ArduPilot SITL's plane.parm 65)
    roll_limit_deg: float = 45.0
    # ArduPlane RLL2SRV_TCONST: the roll lag of that turn (firmware default 0.5 s; plane.parm 0.25)
    roll_time_constant_s: float = 0.5


@dataclass(frozen=True)
class LaunchSpec:
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    given: bool                  # False when defaulted to the convoy position
    heading_deg: float | None = None   # compass heading every aircraft is launched on (runway,
                                       # catapult); None: the plan picks one runway heading and says so
    interval_s: float = 0.0      # the crew's launch cadence: aircraft k takes off k * interval_s
                                 # after the first (0: all at T0, the lab's common start)
    turnaround_s: float = 600.0  # landed -> battery swapped -> ready to launch again


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    source: str
    convoy: ConvoySpec
    sensor: SensorSpec
    aircraft: AircraftSpec
    wind: WindSpec
    plan: PlanSpec
    launch: LaunchSpec
    data: dict = field(compare=False, repr=False)   # the TOML as read
    autopilot: AutopilotSpec = AutopilotSpec()

    def to_dict(self) -> dict:
        """The scenario as read (JSON-ready)."""
        return _plain(self.data)


def _plain(v):
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if hasattr(v, "isoformat"):
        return v.isoformat()
    return v


_SCHEMA = {
    "": {"name", "description", "convoy", "sensor", "aircraft", "wind", "plan", "launch", "autopilot"},
    "convoy": {"lat_deg", "lon_deg", "ground_alt_m"},
    "sensor": {"radius_m", "fov_deg"},
    "aircraft": {"count", "airspeed_mps", "max_bank_deg", "turn_radius_m", "altitude_m", "autopilot",
                 "sysids", "tracking_margin_m", "min_airspeed_mps", "max_airspeed_mps", "takeoff",
                 "endurance_s"},
    "wind": {"speed_mps", "from_deg"},
    "plan": {"layout", "direction", "min_separation_m", "handoff_margin_s", "layer_spacing_m",
             "center_bearing_deg", "flown_radius_error_m", "min_vertical_separation_m",
             "altitude_tolerance_m", "watch_s"},
    "launch": {"lat_deg", "lon_deg", "alt_amsl_m", "heading_deg", "interval_s", "turnaround_s"},
    "autopilot": {"navl1_lim_bank_deg", "navl1_period_s", "compensate_radius", "radius_uncertainty_m",
                  "speed_uncertainty", "sitl_pitot", "sitl_earth", "roll_limit_deg",
                  "roll_time_constant_s"},
}


class _Section:
    """Typed access to one TOML table; every error names the dotted key."""

    def __init__(self, name: str, table: Any):
        self.name = name
        if not isinstance(table, dict):
            if not name:
                raise ScenarioError("scenario", f"expected a table of sections, got {_show(table)}")
            raise ScenarioError(name, f"expected a table [{name}], got {_show(table)}")
        self.t = table
        allowed = _SCHEMA[name]
        for k in table:
            if k not in allowed:
                raise ScenarioError(self.key(k), f"unknown key; expected one of {', '.join(sorted(allowed))}")

    def key(self, k: str) -> str:
        return f"{self.name}.{k}" if self.name else k

    def has(self, k: str) -> bool:
        return k in self.t

    def number(self, k: str, default: Any = ..., *, lo: float | None = None, hi: float | None = None,
               lo_open: bool = False, hi_open: bool = False, what: str = "") -> float | None:
        if k not in self.t:
            if default is ...:
                raise ScenarioError(self.key(k), f"missing; expected a number{what}")
            return default
        v = self.t[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ScenarioError(self.key(k), f"expected a number{what}, got {_show(v)}")
        v = float(v)
        if not math.isfinite(v):
            raise ScenarioError(self.key(k), f"expected a finite number{what}, got {v!r}")
        bad_lo = lo is not None and (v <= lo if lo_open else v < lo)
        bad_hi = hi is not None and (v >= hi if hi_open else v > hi)
        if bad_lo or bad_hi:
            raise ScenarioError(self.key(k), f"{_fmt(v)} is out of range; expected {_range(lo, hi, lo_open, hi_open)}{what}")
        return v

    def integer(self, k: str, default: Any = ..., *, lo: int | None = None, hi: int | None = None) -> int:
        if k not in self.t:
            if default is ...:
                raise ScenarioError(self.key(k), "missing; expected an integer")
            return default
        v = self.t[k]
        if isinstance(v, bool) or not isinstance(v, int):
            raise ScenarioError(self.key(k), f"expected an integer, got {_show(v)}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise ScenarioError(self.key(k), f"{v} is out of range; expected {_range(lo, hi, False, False)}")
        return v

    def choice(self, k: str, options: tuple[str, ...], default: Any = ...) -> str:
        if k not in self.t:
            if default is ...:
                raise ScenarioError(self.key(k), f"missing; expected one of {_opts(options)}")
            return default
        v = self.t[k]
        if not isinstance(v, str) or v not in options:
            raise ScenarioError(self.key(k), f"expected one of {_opts(options)}, got {_show(v)}")
        return v

    def string(self, k: str, default: str = "") -> str:
        v = self.t.get(k, default)
        if not isinstance(v, str):
            raise ScenarioError(self.key(k), f"expected a string, got {_show(v)}")
        return v

    def boolean(self, k: str, default: bool) -> bool:
        v = self.t.get(k, default)
        if not isinstance(v, bool):
            raise ScenarioError(self.key(k), f"expected true or false, got {_show(v)}")
        return v

    def array(self, k: str) -> list | None:
        if k not in self.t:
            return None
        v = self.t[k]
        if not isinstance(v, list):
            raise ScenarioError(self.key(k), f"expected an array, got {_show(v)}")
        return v


def _show(v: Any) -> str:
    kind = {bool: "boolean", int: "integer", float: "number", str: "string", list: "array",
            dict: "table"}.get(type(v), type(v).__name__)
    text = repr(v)
    if len(text) > 40:
        text = text[:37] + "..."
    return f"{kind} {text}"


def _fmt(v: float) -> str:
    return f"{v:g}"


def _opts(options) -> str:
    return " | ".join(f'"{o}"' for o in options)


def _range(lo, hi, lo_open, hi_open) -> str:
    if lo is not None and hi is not None:
        return f"{_fmt(lo)} {'<' if lo_open else '<='} value {'<' if hi_open else '<='} {_fmt(hi)}"
    if lo is not None:
        return f"value {'>' if lo_open else '>='} {_fmt(lo)}"
    return f"value {'<' if hi_open else '<='} {_fmt(hi)}"


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file. Every problem is a one-line ScenarioError."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ScenarioError("scenario", f"file not found: {p}") from None
    except IsADirectoryError:
        raise ScenarioError("scenario", f"expected a TOML file, got a directory: {p}") from None
    except OSError as exc:
        raise ScenarioError("scenario", f"cannot read {p}: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ScenarioError("scenario", f"{p} is not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc).splitlines()[0]
        raise ScenarioError("scenario", f"{p} is not valid TOML: {msg}") from None
    return parse_scenario(data, source=str(p))


def parse_scenario(data: dict, source: str = "<dict>") -> Scenario:
    """Validate a scenario already parsed from TOML (a dict of tables)."""
    top = _Section("", data)
    for name in ("convoy", "sensor", "aircraft"):
        if name not in data:
            raise ScenarioError(name, f"missing section [{name}]")

    cv = _Section("convoy", data["convoy"])
    lat = cv.number("lat_deg", lo=-90, hi=90, what=" (degrees north)")
    lon = cv.number("lon_deg", lo=-180, hi=180, what=" (degrees east)")

    la_given = "launch" in data
    la = _Section("launch", data["launch"]) if la_given else None
    launch_alt = la.number("alt_amsl_m", None, lo=-500, hi=9000, what=" (metres above sea level)") if la else None
    # not given: the launch ground (the vehicles' home when the dry run plans with it)
    ground = cv.number("ground_alt_m", launch_alt if launch_alt is not None else 0.0,
                       lo=-500, hi=9000, what=" (metres above sea level)")
    ground_from = (GROUND_GIVEN if cv.has("ground_alt_m") else
                   GROUND_LAUNCH if launch_alt is not None else GROUND_DEFAULT)
    convoy = ConvoySpec(lat, lon, ground, ground_from)
    if la:
        launch = LaunchSpec(la.number("lat_deg", lo=-90, hi=90, what=" (degrees north)"),
                            la.number("lon_deg", lo=-180, hi=180, what=" (degrees east)"),
                            ground if launch_alt is None else launch_alt, True,
                            la.number("heading_deg", None, lo=0, hi=360, hi_open=True,
                                      what=" (compass degrees the aircraft are launched on, 0 to <360)"),
                            la.number("interval_s", 0.0, lo=0, hi=3600,
                                      what=" (seconds between one take-off and the next)"),
                            la.number("turnaround_s", 600.0, lo=0, hi=86400,
                                      what=" (seconds from landing to ready to launch again)"))
    else:
        launch = LaunchSpec(lat, lon, ground, False)

    ac = _Section("aircraft", data["aircraft"])
    count = ac.integer("count", lo=1, hi=64)
    airspeed = ac.number("airspeed_mps", lo=0, hi=150, lo_open=True, what=" (m/s)")
    bank = ac.number("max_bank_deg", None, lo=0, hi=90, lo_open=True, hi_open=True, what=" (degrees)")
    turn_r = ac.number("turn_radius_m", None, lo=0, lo_open=True, what=" (metres)")
    if bank is None and turn_r is None:
        raise ScenarioError("aircraft.max_bank_deg", "missing; give max_bank_deg (degrees) or turn_radius_m (metres)")
    altitude = ac.number("altitude_m", lo=0, hi=10000, lo_open=True, what=" (metres above the convoy's ground)")
    autopilot = ac.choice("autopilot", AUTOPILOTS, "ardupilot")
    sys_raw = ac.array("sysids")
    if sys_raw is None:
        sysids = tuple(range(1, count + 1))
    else:
        if len(sys_raw) != count:
            raise ScenarioError("aircraft.sysids", f"has {len(sys_raw)} entries; expected one per aircraft (count = {count})")
        for i, s in enumerate(sys_raw):
            if isinstance(s, bool) or not isinstance(s, int) or not 1 <= s <= 255:
                raise ScenarioError(f"aircraft.sysids[{i}]", f"expected an integer MAVLink system id 1..255, got {_show(s)}")
        if len(set(sys_raw)) != len(sys_raw):
            dup = next(s for s in sys_raw if sys_raw.count(s) > 1)
            raise ScenarioError("aircraft.sysids", f"system id {dup} appears twice; expected unique ids")
        sysids = tuple(sys_raw)
    margin = ac.number("tracking_margin_m", 0.0, lo=0, what=" (metres)")
    vmin = ac.number("min_airspeed_mps", None, lo=0, lo_open=True, what=" (m/s)")
    vmax = ac.number("max_airspeed_mps", None, lo=0, lo_open=True, what=" (m/s)")
    if vmin is not None and vmin > airspeed:
        raise ScenarioError("aircraft.min_airspeed_mps", f"{_fmt(vmin)} is above airspeed_mps {_fmt(airspeed)}; expected min <= airspeed")
    if vmax is not None and vmax < airspeed:
        raise ScenarioError("aircraft.max_airspeed_mps", f"{_fmt(vmax)} is below airspeed_mps {_fmt(airspeed)}; expected max >= airspeed")
    takeoff = ac.boolean("takeoff", True)
    endurance = ac.number("endurance_s", None, lo=60, hi=86400, what=" (seconds, take-off to landing)")
    aircraft = AircraftSpec(count, airspeed, bank, turn_r, altitude, autopilot, sysids, margin,
                            vmin, vmax, takeoff, endurance)

    se = _Section("sensor", data["sensor"])
    if se.has("radius_m") and se.has("fov_deg"):
        raise ScenarioError("sensor.fov_deg", "give either sensor.radius_m or sensor.fov_deg, not both")
    if se.has("radius_m"):
        sensor = SensorSpec(se.number("radius_m", lo=0, lo_open=True, what=" (metres)"), None)
    elif se.has("fov_deg"):
        sensor = SensorSpec(None, se.number("fov_deg", lo=0, hi=180, lo_open=True, hi_open=True, what=" (degrees, full cone)"))
    else:
        raise ScenarioError("sensor.radius_m", "missing; give radius_m (metres) or fov_deg (degrees, nadir camera)")

    if "wind" in data:
        wi = _Section("wind", data["wind"])
        speed = wi.number("speed_mps", lo=0, what=" (m/s)")
        slowest = vmin if vmin is not None else airspeed
        if speed >= slowest:
            raise ScenarioError("wind.speed_mps", f"{_fmt(speed)} m/s is not below the slowest airspeed {_fmt(slowest)} m/s; "
                                "a fixed-wing cannot hold a circle in that wind")
        wind = WindSpec(speed, wi.number("from_deg", 0.0 if speed == 0 else ..., lo=0, hi=360, hi_open=True,
                                         what=" (compass degrees the wind blows from)"))
    else:
        wind = WindSpec(0.0, 0.0)

    pl = _Section("plan", data.get("plan", {}))
    err_raw = pl.array("flown_radius_error_m")
    err = None
    if err_raw is not None:
        if len(err_raw) != 2 or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in err_raw):
            raise ScenarioError("plan.flown_radius_error_m", f"expected [min_m, max_m], two numbers, got {_show(err_raw)}")
        if not err_raw[0] <= 0 <= err_raw[1]:
            raise ScenarioError("plan.flown_radius_error_m", f"expected min_m <= 0 <= max_m, got {_show(err_raw)}")
        err = (float(err_raw[0]), float(err_raw[1]))
    plan = PlanSpec(
        layout=pl.choice("layout", LAYOUTS, "shared"),
        direction=pl.choice("direction", DIRECTIONS, "ccw"),
        min_separation_m=pl.number("min_separation_m", 50.0, lo=0, what=" (metres)"),
        handoff_margin_s=pl.number("handoff_margin_s", 0.0, lo=0, what=" (seconds)"),
        layer_spacing_m=pl.number("layer_spacing_m", 30.0, lo=0, what=" (metres)"),
        center_bearing_deg=pl.number("center_bearing_deg", None, lo=0, hi=360, hi_open=True, what=" (compass degrees)"),
        flown_radius_error_m=err,
        min_vertical_separation_m=pl.number("min_vertical_separation_m", 30.0, lo=0, hi=1000, what=" (metres)"),
        altitude_tolerance_m=pl.number("altitude_tolerance_m", 5.0, lo=0, hi=100, what=" (metres)"),
        watch_s=pl.number("watch_s", None, lo=0, hi=7 * 86400, lo_open=True, what=" (seconds)"),
    )
    au = _Section("autopilot", data.get("autopilot", {}))
    autopilot_spec = AutopilotSpec(
        navl1_lim_bank_deg=au.number("navl1_lim_bank_deg", 0.0, lo=0, hi=89, what=" (degrees; 0 = off)"),
        navl1_period_s=au.number("navl1_period_s", 15.0, lo=1, hi=60, what=" (seconds)"),
        compensate_radius=au.boolean("compensate_radius", True),
        radius_uncertainty_m=au.number("radius_uncertainty_m", 3.0, lo=0, hi=100, what=" (metres)"),
        speed_uncertainty=au.number("speed_uncertainty", 0.08, lo=0, hi=0.5, what=" (fraction of the airspeed)"),
        sitl_pitot=au.boolean("sitl_pitot", False),
        sitl_earth=au.boolean("sitl_earth", False),
        roll_limit_deg=au.number("roll_limit_deg", 45.0, lo=5, hi=89, what=" (degrees)"),
        roll_time_constant_s=au.number("roll_time_constant_s", 0.5, lo=0.05, hi=2, what=" (seconds)"),
    )
    return Scenario(top.string("name", Path(source).stem if source != "<dict>" else "scenario"),
                    top.string("description"), source, convoy, sensor, aircraft, wind, plan, launch,
                    data, autopilot_spec)
