"""A simulated fixed-wing autopilot flying a stored mission: the in-the-air half of a fake vehicle.

No sockets and no MAVLink here: the wire side (the vehicle endpoint) stores mission items into an
``Aircraft`` as ``SimItem``s, sends it commands (arm, mode, start, speed, reposition), advances it
with ``step(dt_s)`` and turns the returned ``Event``s and the state properties into telemetry.

Two personalities, following the real autopilots (see shared/reference/mavlink-facts.md, §1-3):

ArduPilot (ArduPlane)
  item 0 is home and execution starts at 1; DO_* items after a NAV item run as soon as that NAV
  item starts; loiter radius |p3| <= 1 means WP_LOITER_RAD; LOITER_TIME uses WP_LOITER_RAD and
  only p3 < 0 selects CCW; NAV_DELAY is skipped while armed; loiters with an exit (TURNS, TIME,
  TO_ALT) leave only when the circle's tangent at the aircraft's projection onto the aimed circle
  is within 10 deg of the bearing from there to the next waypoint (isHeadingLinedUp), the window
  widening 10 deg per further lap; the radius L1 aims at is loiter_radius():
  r * EAS2TAS^2 at the altitude the barometer believes it is at; the mission end switches to RTL.
PX4 (fixed-wing)
  no home slot, execution starts at 0; items run strictly in order; the loiter radius is used as
  given (0 -> NAV_LOITER_RAD); LOITER_TURNS is not executed (PX4 refuses it on upload); NAV_DELAY
  waits; a loiter's exit heading is only enforced with force-heading and a next waypoint beyond
  1.2 R; the mission end loiters at the last position. Guidance is the same L1 law with PX4-like
  tuning (NPFG_PERIOD, NPFG_DAMPING); PX4's NPFG itself is not reproduced.

Physics (kinematics.py) runs at 50 Hz, guidance and mission logic at 10 Hz (ArduPlane's navigate
rate). Time only advances in ``step``; the same inputs and seed give the same flight, whatever
the step size.

Calibration (sitl_tests/sim_air/test_loiter_calibration.py): flying the missions of the four
ArduPlane SITL logs in shared/data/arduplane, the fake flies 158.1 / 207.0 / 306.3 m for
-150 / +200 / -300 m commanded (logs: 158.1 / 206.9 / 306.1) and 206.9 (204.7-210.2) in 6 m/s
wind (log: 207.0 (204.3-209.8)), with the same bank angle around the circle. Two physical
effects make the circle wider than commanded, both from the real code or the real logs:
loiter_radius() scales by EAS2TAS^2 at the altitude the barometer believes (x1.0097 at 100 m when
armed before the GPS gave a field elevation, as in those logs; x1.068 at 684 m otherwise, which
reproduces the README's other flights 150 -> 167, 200 -> 218, 182 -> 199.6), and the L1 circle
law settles outside that radius because SITL's plane turns with ~0.75 g tan(bank)
(SIM_TURN_EFF): k (Kx e + V^2/r) = V^2/r gives the offset e. NAVL1_PERIOD defaults to 15 s,
SITL's plane.parm value (firmware default 17).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from convoy_mav import geo
from convoy_mav.planner.loiter import turn_efficiency_at
from convoy_mav.sim import guidance as gd
from convoy_mav.sim.kinematics import (AirframeLimits, DubinsState, Gusts, advance, eas2tas_air,
                                       eas2tas_isa)

PHYSICS_HZ = 50
NAV_DIVIDER = 5                  # guidance at PHYSICS_HZ / NAV_DIVIDER = 10 Hz
TICK_S = 1.0 / PHYSICS_HZ
NAV_DT_S = TICK_S * NAV_DIVIDER

MODES = ("MANUAL", "AUTO", "GUIDED", "LOITER", "RTL")
PERSONALITIES = ("ardupilot", "px4")

# MAV_CMD values used here (common.xml)
CMD_NAV_WAYPOINT = 16
CMD_NAV_LOITER_UNLIM = 17
CMD_NAV_LOITER_TURNS = 18
CMD_NAV_LOITER_TIME = 19
CMD_NAV_RETURN_TO_LAUNCH = 20
CMD_NAV_LAND = 21
CMD_NAV_TAKEOFF = 22
CMD_NAV_LOITER_TO_ALT = 31
CMD_NAV_DELAY = 93
CMD_DO_JUMP = 177
CMD_DO_CHANGE_SPEED = 178
CMD_DO_LAND_START = 189
NAV_CMD_LIMIT = 95               # MAV_CMD_NAV_LAST: ids below this are NAV commands

_AP_NAMES = {CMD_NAV_WAYPOINT: "WP", CMD_NAV_LOITER_UNLIM: "LoitUnlim",
             CMD_NAV_LOITER_TURNS: "LoitTurns", CMD_NAV_LOITER_TIME: "LoitTime",
             CMD_NAV_RETURN_TO_LAUNCH: "RTL", CMD_NAV_LAND: "Land", CMD_NAV_TAKEOFF: "Takeoff",
             CMD_NAV_LOITER_TO_ALT: "LoitAltitude", CMD_NAV_DELAY: "Delay",
             CMD_DO_JUMP: "Jump", CMD_DO_CHANGE_SPEED: "ChangeSpeed", CMD_DO_LAND_START: "LandStart"}

ARDUPILOT_DEFAULTS: dict[str, float] = {
    "WP_LOITER_RAD": 60.0,        # m; negative makes CCW the default direction
    "WP_RADIUS": 90.0,            # m, waypoint acceptance
    "ROLL_LIMIT_DEG": 45.0,
    "RLL2SRV_TCONST": 0.5,        # s, roll controller time constant (the roll lag)
    "AIRSPEED_CRUISE": 22.0,      # m/s EAS (formerly TRIM_ARSPD_CM)
    "AIRSPEED_MIN": 10.0,
    "AIRSPEED_MAX": 30.0,
    "MIN_GROUNDSPD": 0.0,         # m/s; DO_CHANGE_SPEED type 1 sets it
    "TRIM_THROTTLE": 48.0,
    "NAVL1_PERIOD": 15.0,         # ArduPilot SITL's plane.parm value (firmware default 17)
    "NAVL1_DAMPING": 0.75,
    "NAVL1_LIM_BANK": 0.0,
    "TECS_CLMB_MAX": 5.0,
    "TECS_SINK_MAX": 5.0,
    "RTL_ALTITUDE": 100.0,        # m above home
    "BARO_FIELD_ELV": 0.0,        # field elevation the barometer assumes until it learns one
    "SIM_ORIGIN_S": 20.0,         # s after boot when GPS gives the field elevation (if disarmed)
    "SIM_TURN_EFF": 0.748,        # airframe turn efficiency, calibrated on SITL logs, at ...
    "SIM_TURN_EFF_VREF": 23.5,    # ... this true airspeed (m/s); it falls with the speed as ArduPilot
                                  # SITL's does (planner.loiter.turn_efficiency_at); 0: constant
    "SIM_AIR_TEMP_C": 30.0,       # simulated air temperature (SITL's)
    "SIM_PITOT_SITL": 0.0,        # 1: ArduPilot SITL's pitot artifact (see _nav_tick); 0: real physics
    "SIM_EARTH_SITL": 0.0,        # 1: the world is ArduPilot SITL's flat sphere (geo "ardupilot"); 0: WGS-84
    "SIM_ARSPD_ERR": 0.0,         # airspeed calibration error: true airspeed flown = expected * (1 + this)
    "SIM_TKOFF_ROLL_DELAY_S": 0.8,   # SITL: the take-off roll begins 0.8 s after AUTO is acknowledged
    "SIM_TKOFF_SPEED_RATIO": 1.22,   # SITL's full-throttle climb-out reaches 26.5-27.4 m/s EAS for 22
    "SIM_WIND_T_ALT": 0.0,        # > 0: wind weaker below this height, as ArduPilot SITL's (its 60 m)
    "ALT_SLOPE_MIN": 15.0,        # m; smaller altitude changes between waypoints are not sloped
    # the battery as ArduPilot SITL's plane draws it (SIM_Plane.cpp: V = SIM_BATT_VOLTAGE - 0.7 thr,
    # I = V / SIM_BATT_VOLTAGE * 50 thr^2 A; AP_BattMonitor integrates I into consumed mAh)
    "SIM_BATT_VOLTAGE": 12.6,
    "BATT_CAPACITY": 0.0,         # mAh; 0: not known, SYS_STATUS says -1 % (ArduPilot's default is
                                  # 3300, which SITL's draw empties in ~17 min: tests give their own)
    "BATT_LOW_MAH": 0.0,          # remaining mAh that triggers the low failsafe (0: off)
    "BATT_FS_LOW_ACT": 0.0,       # 0 none, 1 RTL, 2 Land (the mission's landing sequence, else RTL)
}

PX4_DEFAULTS: dict[str, float] = {
    "NAV_LOITER_RAD": 80.0,       # m (PX4 PR #19408); negative makes CCW the default
    "NAV_ACC_RAD": 10.0,
    "FW_R_LIM": 50.0,             # deg
    "FW_AIRSPD_TRIM": 15.0,
    "FW_AIRSPD_MIN": 10.0,
    "FW_AIRSPD_MAX": 30.0,
    "FW_THR_TRIM": 60.0,
    "NPFG_PERIOD": 10.0,
    "NPFG_DAMPING": 0.7,
    "FW_T_CLMB_MAX": 5.0,
    "FW_T_SINK_MAX": 5.0,
    # the altitude reference TECS follows in a mission climbs and sinks at these rates
    # (fw_mode_manager_params.c; PX4 SIH descended from its hold layers at 1.8-2.0 m/s)
    "FW_T_CLMB_R_SP": 3.0,
    "FW_T_SINK_R_SP": 2.0,
    # a waypoint is reached only within this height of it (navigator_params.c, MissionBlock::
    # is_mission_item_reached_or_completed); short of it the aircraft circles back to the point
    "NAV_FW_ALT_RAD": 10.0,
    "RTL_RETURN_ALT": 60.0,
    # calibrated on PX4's SIH fixed-wing (sitl_tests/data/px4): LOITER_UNLIM +-150 m at 60 m was
    # flown at 150.19 / 150.32 m; NPFG holds the circle much tighter than ArduPlane's L1 on
    # SITL's plane (0.748), so the fake's L1 law gets a near-ideal turn efficiency
    "SIM_TURN_EFF": 0.94,
    "SIM_AIR_TEMP_C": 30.0,
    "SIM_ARSPD_ERR": 0.0,
    # the same draw as the ArduPilot fake (PX4 SIH's is not modelled here); battery states from
    # the remaining fraction (BAT_LOW_THR / BAT_CRIT_THR / BAT_EMERGEN_THR)
    "SIM_BATT_VOLTAGE": 12.6,
    "BAT1_CAPACITY": -1.0,        # mAh; -1: not known (PX4's default), SYS_STATUS says -1 %
    "BAT_LOW_THR": 0.15,
    "BAT_CRIT_THR": 0.07,
    "BAT_EMERGEN_THR": 0.05,
    "COM_LOW_BAT_ACT": 0.0,       # 0 warning, 2 land, 3 return at critical (commander_params.c);
                                  # the fake returns (RTL) for 2 and 3 at critical
}


@dataclass(frozen=True)
class SimItem:
    """A stored mission item, as the autopilot keeps it (MISSION_ITEM_INT fields)."""

    seq: int
    frame: int
    command: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int                  # latitude, degrees * 1e7
    y: int                  # longitude, degrees * 1e7
    z: float                # altitude, metres, datum per frame
    autocontinue: int = 1


@dataclass(frozen=True)
class Event:
    """Something that happened during ``step``; the wire side turns it into MAVLink.

    kinds: "reached" (seq: MISSION_ITEM_REACHED), "current" (seq: new MISSION_CURRENT),
    "text" (severity, text: STATUSTEXT), "mode" (text: new mode, changed by the autopilot itself),
    "landed" (touchdown after NAV_LAND; the aircraft disarms), "armed" / "disarmed".
    """

    kind: str
    seq: int = -1
    severity: int = 6
    text: str = ""


class _Nav:
    """What the aircraft is doing laterally right now (one mutable object per aircraft)."""

    __slots__ = ("kind", "seq", "a_e", "a_n", "b_e", "b_n", "c_e", "c_n", "radius_m",
                 "direction", "alt_m", "hold", "hold_value", "xtrack", "force_heading",
                 "on_circle", "sum_deg", "last_bearing", "t_start_s", "exiting", "done",
                 "turn_angle_deg", "accept_m", "slope_from_m")

    def __init__(self, kind: str, seq: int = -1):
        self.kind = kind          # "ground" "takeoff" "line" "loiter" "land" "wings_level"
        self.seq = seq
        self.a_e = self.a_n = self.b_e = self.b_n = 0.0
        self.c_e = self.c_n = 0.0
        self.radius_m = 0.0
        self.direction = 1
        self.alt_m = 0.0
        self.hold = "unlim"       # "unlim" "turns" "time" "alt" (loiters) / "delay"
        self.hold_value = 0.0
        self.xtrack = False
        self.force_heading = True
        self.on_circle = False
        self.sum_deg = 0.0
        self.last_bearing = 0.0
        self.t_start_s = -1.0
        self.exiting = False
        self.done = False
        self.turn_angle_deg = 90.0    # turn onto the next leg (ArduPlane's next_turn_angle)
        self.accept_m = 0.0           # the item's own acceptance radius (0: the autopilot's)
        self.slope_from_m = None      # ArduPlane's altitude slope: altitude at the leg's start


class LocalGeodetic:
    """ENU metres -> (lat_deg, lon_deg) near a reference point, fast: a bivariate quartic fitted
    to ``geo.enu2geodetic`` on a grid spanning +-``span_m`` (81 library calls at construction).

    Telemetry converts positions at 10 Hz per vehicle; the library call costs ~90 us, this
    ~1 us. Within the span it agrees with geo to well under a millimetre (tested); beyond it,
    or for heights, geo itself is used.
    """

    __slots__ = ("lat0_deg", "lon0_deg", "alt0_m", "span_m", "earth", "_clat", "_clon")

    def __init__(self, lat0_deg: float, lon0_deg: float, alt0_m: float, span_m: float = 20000.0,
                 earth: str = "wgs84"):
        import numpy as np     # only at construction

        self.lat0_deg, self.lon0_deg, self.alt0_m, self.span_m = lat0_deg, lon0_deg, alt0_m, span_m
        self.earth = earth
        g = np.linspace(-1.0, 1.0, 9)
        rows, lats, lons = [], [], []
        for u in g:
            for v in g:
                lat, lon, _a = geo.enu2geodetic(u * span_m, v * span_m, 0.0, lat0_deg, lon0_deg,
                                                alt0_m, earth=earth)
                rows.append(self._terms(u, v))
                lats.append(lat - lat0_deg)
                lons.append((lon - lon0_deg + 180.0) % 360.0 - 180.0)   # across the antimeridian
        a = np.array(rows)
        self._clat = tuple(float(c) for c in np.linalg.lstsq(a, np.array(lats), rcond=None)[0])
        self._clon = tuple(float(c) for c in np.linalg.lstsq(a, np.array(lons), rcond=None)[0])

    @staticmethod
    def _terms(u: float, v: float) -> tuple[float, ...]:
        uu, vv = u * u, v * v
        return (1.0, u, v, uu, u * v, vv, uu * u, uu * v, u * vv, vv * v,
                uu * uu, uu * u * v, uu * vv, u * vv * v, vv * vv)

    def latlon(self, east_m: float, north_m: float) -> tuple[float, float]:
        if abs(east_m) > self.span_m or abs(north_m) > self.span_m:
            lat, lon, _a = geo.enu2geodetic(east_m, north_m, 0.0, self.lat0_deg, self.lon0_deg,
                                            self.alt0_m, earth=self.earth)
            return lat, lon
        t = self._terms(east_m / self.span_m, north_m / self.span_m)
        a, b = self._clat, self._clon
        lon = self.lon0_deg + sum(x * y for x, y in zip(b, t))
        if lon > 180.0 or lon < -180.0:
            lon = (lon + 180.0) % 360.0 - 180.0
        return self.lat0_deg + sum(x * y for x, y in zip(a, t)), lon


def _same_item(a: SimItem, b: SimItem) -> bool:
    def same(x: float, y: float) -> bool:       # NaN (a field not set) equals NaN
        return x == y or (x != x and y != y)
    return (a.command, a.frame, a.x, a.y) == (b.command, b.frame, b.x, b.y) and all(
        same(x, y) for x, y in ((a.z, b.z), (a.param1, b.param1), (a.param2, b.param2),
                                (a.param3, b.param3), (a.param4, b.param4)))


def _wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Aircraft:
    """A simulated fixed-wing autopilot (ArduPlane or PX4 personality) flying its stored mission.

    Positions: ENU metres from home (``east_m``, ``north_m``, ``relative_alt_m``) and geodetic at
    the edge (``lat_deg``, ``lon_deg``, ``alt_amsl_m``). ``airspeed_mps`` is equivalent airspeed
    (what VFR_HUD reports); the aircraft flies at the true airspeed of the simulated air.
    """

    def __init__(self, *, personality: str, home_lat_deg: float, home_lon_deg: float,
                 home_alt_amsl_m: float, airspeed_mps: float = 22.0, max_bank_deg: float = 45.0,
                 wind_speed_mps: float = 0.0, wind_from_deg: float = 0.0, gust_mps: float = 0.0,
                 params: dict[str, float] | None = None, seed: int = 0,
                 start_airborne: bool = False, start_alt_m: float = 100.0,
                 start_heading_deg: float = 0.0, limits: AirframeLimits | None = None):
        if personality not in PERSONALITIES:
            raise ValueError(f"personality: got {personality!r}, expected one of {PERSONALITIES}")
        self.personality = personality
        self._ap = personality == "ardupilot"
        self.home_lat_deg = float(home_lat_deg)
        self.home_lon_deg = float(home_lon_deg)
        self.home_alt_amsl_m = float(home_alt_amsl_m)
        p = dict(ARDUPILOT_DEFAULTS if self._ap else PX4_DEFAULTS)
        if self._ap:
            p["AIRSPEED_CRUISE"] = float(airspeed_mps)
            p["ROLL_LIMIT_DEG"] = float(max_bank_deg)
        else:
            p["FW_AIRSPD_TRIM"] = float(airspeed_mps)
            p["FW_R_LIM"] = float(max_bank_deg)
        if params:
            p.update({k: float(v) for k, v in params.items()})
        self.params: dict[str, float] = p
        self._base_limits = limits or AirframeLimits()
        self._limits = self._base_limits
        self._sync_limits()
        w = float(wind_speed_mps)
        self._wind_e = -w * math.sin(math.radians(wind_from_deg))   # wind blows *from* that bearing
        self._wind_n = -w * math.cos(math.radians(wind_from_deg))
        self._gusts = Gusts(gust_mps, seed)

        self._ticks = 0
        self._carry_s = 0.0
        psi = math.radians(90.0 - start_heading_deg)
        if start_airborne:
            eas = self._cruise_eas()
            self._s = DubinsState(up_m=float(start_alt_m), psi_rad=psi, eas_mps=eas,
                                  tas_mps=eas * self._eas2tas(float(start_alt_m)), airborne=True)
            self._armed = True
            self._mode = "LOITER"
        else:
            self._s = DubinsState(psi_rad=psi)
            self._armed = False
            self._mode = "MANUAL"
        # autopilot's barometric datum: ArduPlane learns the field elevation from GPS only
        # while disarmed (so an aircraft armed early keeps BARO_FIELD_ELV, usually 0)
        self._field_elev_m = self.params.get("BARO_FIELD_ELV", 0.0)
        self._mission: list[SimItem] = []
        self._enu: list[tuple[float, float, float] | None] = []
        self._current_seq = 0
        self._do_done_upto = -1
        self._jump_left: dict[int, int] = {}
        self._nav = _Nav("ground")
        self._prev_e = 0.0
        self._prev_n = 0.0
        self._prev_alt_m = 0.0
        self._eas_target = self._cruise_eas()
        self._alt_target_m = self._s.up_m
        self._bank_cmd = 0.0
        self._climb_cmd = 0.0
        self._events: list[Event] = []
        self._geo_cache_tick = -1
        self._geodetic = LocalGeodetic(self.home_lat_deg, self.home_lon_deg, self.home_alt_amsl_m,
                                       earth=self._earth())
        self._geo_cache = (self.home_lat_deg, self.home_lon_deg, self.home_alt_amsl_m)
        if start_airborne:
            self._enter_hold_here()

    # ------------------------------------------------------------------ state (read-only)
    @property
    def time_s(self) -> float:
        return self._ticks * TICK_S + self._carry_s

    @property
    def east_m(self) -> float:
        return self._s.east_m

    @property
    def north_m(self) -> float:
        return self._s.north_m

    @property
    def relative_alt_m(self) -> float:
        return self._s.up_m

    def position_geodetic(self) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_amsl_m), converted once per physics tick (LocalGeodetic)."""
        if self._geo_cache_tick != self._ticks:
            if self._geodetic.earth != self._earth():     # SIM_EARTH_SITL changed
                self._geodetic = LocalGeodetic(self.home_lat_deg, self.home_lon_deg, self.home_alt_amsl_m,
                                               earth=self._earth())
            s = self._s
            lat, lon = self._geodetic.latlon(s.east_m, s.north_m)
            self._geo_cache = (lat, lon, self.home_alt_amsl_m + s.up_m)
            self._geo_cache_tick = self._ticks
        return self._geo_cache

    @property
    def lat_deg(self) -> float:
        return self.position_geodetic()[0]

    @property
    def lon_deg(self) -> float:
        return self.position_geodetic()[1]

    @property
    def alt_amsl_m(self) -> float:
        return self.home_alt_amsl_m + self._s.up_m

    @property
    def heading_deg(self) -> float:
        """Ground course, compass degrees [0, 360)."""
        s = self._s
        if s.vel_east_mps == 0.0 and s.vel_north_mps == 0.0:
            return self.yaw_deg
        return math.degrees(math.atan2(s.vel_east_mps, s.vel_north_mps)) % 360.0

    @property
    def yaw_deg(self) -> float:
        """Nose (air-relative) heading, compass degrees [0, 360)."""
        return (90.0 - math.degrees(self._s.psi_rad)) % 360.0

    @property
    def roll_deg(self) -> float:
        return math.degrees(self._s.bank_rad)

    @property
    def pitch_deg(self) -> float:
        s = self._s
        return math.degrees(math.atan2(s.climb_mps, s.tas_mps)) if s.tas_mps > 0.5 else 0.0

    @property
    def airspeed_mps(self) -> float:
        """Equivalent airspeed (m/s), as an airspeed sensor and VFR_HUD report it."""
        return self._s.eas_mps

    @property
    def true_airspeed_mps(self) -> float:
        return self._s.tas_mps

    @property
    def groundspeed_mps(self) -> float:
        return math.hypot(self._s.vel_east_mps, self._s.vel_north_mps)

    @property
    def vel_north_mps(self) -> float:
        return self._s.vel_north_mps

    @property
    def vel_east_mps(self) -> float:
        return self._s.vel_east_mps

    @property
    def climb_mps(self) -> float:
        return self._s.climb_mps

    @property
    def throttle_pct(self) -> float:
        if not self._armed:
            return 0.0
        s = self._s
        if not s.airborne:
            return 100.0 if s.tas_mps > 0.0 or self._nav.kind == "takeoff" else 0.0
        trim = self.params.get("TRIM_THROTTLE", self.params.get("FW_THR_TRIM", 50.0))
        # per m/s of climb: ArduPlane SITL climbed 3.8-4.8 m/s at 61-62 % for its 48 % cruise
        # (sitl_tests/data/arduplane/battery-rtl); PX4 not measured
        per_climb = 3.0 if self._ap else 8.0
        thr = trim + per_climb * s.climb_mps + 5.0 * (self._eas_target - s.eas_mps)
        return min(max(thr, 0.0), 100.0)

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def airborne(self) -> bool:
        return self._s.airborne

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def mission(self) -> list[SimItem]:
        return list(self._mission)

    @property
    def current_seq(self) -> int:
        return self._current_seq

    @property
    def first_seq(self) -> int:
        """Where execution starts: 1 on ArduPilot (0 is home), 0 on PX4."""
        return 1 if self._ap else 0

    @property
    def wind_east_mps(self) -> float:
        return self._wind_e + self._gusts.east_mps

    @property
    def wind_north_mps(self) -> float:
        return self._wind_n + self._gusts.north_mps

    @property
    def loiter_center_enu_m(self) -> tuple[float, float] | None:
        """Centre of the circle being flown (ENU metres from home), None when not circling."""
        n = self._nav
        return (n.c_e, n.c_n) if n.kind == "loiter" else None

    @property
    def loiter_radius_m(self) -> float:
        """Commanded radius of the circle being flown (before ArduPlane's altitude scaling)."""
        return self._nav.radius_m if self._nav.kind == "loiter" else 0.0

    @property
    def loiter_direction(self) -> int:
        """+1 clockwise, -1 counter-clockwise, 0 when not circling."""
        return self._nav.direction if self._nav.kind == "loiter" else 0

    # ------------------------------------------------------------------ predictions
    def loiter_aim_radius_m(self, radius_m: float, alt_m: float | None = None) -> float:
        """Radius the guidance law aims at for a commanded loiter radius at a relative altitude."""
        r = abs(radius_m)
        if not self._ap:
            return r
        alt = self._s.up_m if alt_m is None else alt_m
        return gd.ardupilot_loiter_radius_m(
            r, baro_alt_amsl_m=alt + self._field_elev_m,
            loiter_bank_limit_deg=self.params.get("NAVL1_LIM_BANK", 0.0),
            target_airspeed_mps=self._cruise_eas())

    def expected_loiter_radius_m(self, radius_m: float, alt_m: float | None = None) -> float:
        """Steady calm-air radius this aircraft will fly for a commanded radius at a relative
        altitude, at its cruise speed (guidance.steady_loiter_radius_m). In wind it is the mean
        radius to within about 1 %."""
        alt = self._s.up_m if alt_m is None else alt_m
        v = self._cruise_eas() * self._eas2tas(alt)
        return gd.steady_loiter_radius_m(self.loiter_aim_radius_m(radius_m, alt), v,
                                         period_s=self._period(),
                                         turn_efficiency=self._limits.turn_efficiency,
                                         roll_limit_deg=math.degrees(self._roll_limit_rad()))

    # ------------------------------------------------------------------ commands
    def set_mission(self, items: list[SimItem], current_seq: int = -1) -> None:
        """Replace the stored mission (the full list as this autopilot stores it).

        current_seq: the item the upload marked current (-1: none); PX4 makes it its current
        item, ArduPilot ignores it (pass -1)."""
        old = self._mission
        cur = self._current_seq
        if not self._ap:
            if len(old) == len(items) and all(_same_item(a, b) for a, b in zip(old, items)):
                # PX4 keys a mission by the CRC of its items (the current flag not included):
                # the same mission again is not even handed to the navigator
                # (MavlinkMissionManager::handle_mission_item "Only need to update if the
                # mission actually changed")
                return
            if 0 <= current_seq < len(items):
                cur = current_seq
        # ArduPlane flies its in-memory copy of the current nav command: a re-uploaded mission
        # ("replace_cmd ... will have no effect until the command is restarted", AP_Mission.cpp)
        # changes it only at MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT. PX4 re-reads it at
        # once: a new mission while active resets the triplets and flies the current item of the
        # new mission, the one the upload marked current, else the same index
        # (MissionBase::updateMavlinkMission -> onMissionUpdate; flown on PX4 SITL 02e73e3b:
        # sitl_tests/data/px4/inflight.json).
        keep = (self._mode == "AUTO" and cur == self._current_seq and cur < len(old) and cur < len(items)
                and (self._ap or _same_item(old[cur], items[cur])))
        self._current_seq = cur
        self._mission = list(items)
        self._enu = []
        for it in self._mission:
            if it.command < NAV_CMD_LIMIT and (it.x != 0 or it.y != 0):
                e, n, _u = geo.geodetic2enu(it.x / 1e7, it.y / 1e7, self.home_alt_amsl_m,
                                            self.home_lat_deg, self.home_lon_deg,
                                            self.home_alt_amsl_m, earth=self._earth())
                self._enu.append((e, n, self._rel_alt(it)))
            else:
                self._enu.append(None)
        if keep:
            return                        # the item being flown is unchanged: carry on flying it
        self._jump_left = {}
        if self._current_seq >= len(self._mission):
            self._current_seq = 0
        if self._mode == "AUTO":
            if self._has_mission():
                self._start_at(max(self._current_seq, self.first_seq))
            else:
                self._mission_end()

    def set_current(self, seq: int) -> bool:
        if self._ap and seq == 0:
            seq = 1                       # ArduPilot never executes its home slot
        if not 0 <= seq < len(self._mission):
            return False
        self._current_seq = seq
        if self._mode == "AUTO":
            self._start_at(seq)
        else:
            self._emit(Event("current", seq=seq))
        return True

    def arm(self, armed: bool) -> bool:
        if armed == self._armed:
            return True
        if not armed and self._s.airborne:
            return False                  # both autopilots refuse to disarm in flight
        self._armed = armed
        self._emit(Event("armed" if armed else "disarmed"))
        if not armed:
            self._s.eas_mps = self._s.tas_mps = 0.0
        return True

    def set_mode(self, mode: str) -> bool:
        mode = mode.upper()
        if mode not in MODES:
            return False
        if mode == self._mode:
            return True                   # re-selecting the current mode changes nothing
        if mode == "AUTO":
            if not self._has_mission():
                return False
            self._set_mode("AUTO", announce=False)
            self._start_at(max(self._current_seq, self.first_seq))
            return True
        self._set_mode(mode, announce=False)
        if mode == "LOITER" or mode == "GUIDED":
            self._enter_hold_here()
        elif mode == "RTL":
            self._enter_rtl()
        else:
            self._nav = _Nav("wings_level" if self._s.airborne else "ground")
        return True

    def start_mission(self) -> bool:
        """MAV_CMD_MISSION_START: AUTO from the first item."""
        if not self._has_mission():
            return False
        self._jump_left = {}
        self._set_mode("AUTO", announce=False)
        self._start_at(self.first_seq)
        return True

    def change_speed(self, speed_type: int, speed_mps: float, throttle_pct: float = -1.0) -> bool:
        """MAV_CMD_DO_CHANGE_SPEED with each autopilot's semantics (facts sheet §2)."""
        p = self.params
        if self._ap:
            if throttle_pct is not None and 1.0 <= throttle_pct <= 100.0:
                p["TRIM_THROTTLE"] = float(throttle_pct)
            if speed_mps == -2.0:
                self._eas_target = p["AIRSPEED_CRUISE"]
                return True
            if speed_mps < 0.0:
                return speed_type in (0, 1)
            if speed_type == 0:
                if not p["AIRSPEED_MIN"] <= speed_mps <= p["AIRSPEED_MAX"]:
                    return False
                self._eas_target = float(speed_mps)
                return True
            if speed_type == 1:
                p["MIN_GROUNDSPD"] = float(speed_mps)    # not a target speed on ArduPlane
                return True
            return False
        if speed_mps == -2.0:
            self._eas_target = p["FW_AIRSPD_TRIM"]
            return True
        if speed_mps > 0.0 and speed_type in (0, 1):     # PX4 does not tell air from ground
            self._eas_target = min(max(float(speed_mps), p["FW_AIRSPD_MIN"]), p["FW_AIRSPD_MAX"])
            return True
        return speed_mps == -1.0

    def reposition(self, lat_deg: float, lon_deg: float, alt_m: float, radius_m: float = 0.0,
                   ccw: bool = False) -> bool:
        """MAV_CMD_DO_REPOSITION: GUIDED loiter around a point (alt_m relative to home).

        lat/lon 0 keep the current position; radius_m <= 0 uses the default loiter radius.
        """
        if not self._armed or not self._s.airborne:
            return False
        if lat_deg == 0.0 and lon_deg == 0.0:
            e, n = self._s.east_m, self._s.north_m
        else:
            e, n, _u = geo.geodetic2enu(lat_deg, lon_deg, self.home_alt_amsl_m, self.home_lat_deg,
                                        self.home_lon_deg, self.home_alt_amsl_m, earth=self._earth())
        self._set_mode("GUIDED", announce=False)
        r, d = self._default_radius()
        if radius_m > 0.0:
            r, d = float(radius_m), (-1 if ccw else 1)
        self._set_loiter(e, n, r, d, float(alt_m))
        return True

    # ------------------------------------------------------------------ time
    def step(self, dt_s: float) -> list[Event]:
        """Advance simulated time by dt_s; returns what happened, in order (including the events
        of commands given since the previous step). Time below one 20 ms physics tick is
        carried over to the next call."""
        if dt_s < 0.0:
            raise ValueError(f"dt_s: got {dt_s}, expected >= 0")
        total = self._carry_s + dt_s
        n = int(total / TICK_S + 1e-9)
        self._carry_s = total - n * TICK_S
        if self._carry_s < 0.0:
            self._carry_s = 0.0
        s = self._s
        t_alt = self.params.get("SIM_WIND_T_ALT", 0.0)
        for _ in range(n):
            if self._ticks % NAV_DIVIDER == 0:
                self._nav_tick()
            we = self._wind_e + self._gusts.east_mps
            wn = self._wind_n + self._gusts.north_mps
            if t_alt > 0.0 and s.up_m < t_alt:
                # ArduPilot SITL's default wind profile (SITL_State.cpp, SIM_WIND_T 0): the wind
                # speed times sqrt(height / SIM_WIND_T_ALT) below that height
                k = math.sqrt(max(s.up_m, 0.0) / t_alt)
                we, wn = we * k, wn * k
            advance(s, self._limits, TICK_S, bank_cmd_rad=self._bank_cmd,
                    climb_cmd_mps=self._climb_cmd, eas_cmd_mps=self._eas_cmd(),
                    eas2tas=self._k_tas, wind_east_mps=we, wind_north_mps=wn,
                    # TECS's pace is ArduPlane SITL's (sitl_tests/fidelity); PX4 is not calibrated
                    tecs_paced=self._ap and self._nav.kind != "takeoff")
            self._ticks += 1
            self._drain(TICK_S)
        ev, self._events = self._events, []
        return ev

    # ------------------------------------------------------------------ battery
    _consumed_mah = 0.0
    _batt_fs = False

    def _capacity_mah(self) -> float:
        return float(self.params.get("BATT_CAPACITY" if self._ap else "BAT1_CAPACITY", 0.0) or 0.0)

    @property
    def battery_v(self) -> float:
        return self.params.get("SIM_BATT_VOLTAGE", 12.6) - 0.7 * self.throttle_pct / 100.0

    @property
    def battery_a(self) -> float:
        thr = self.throttle_pct / 100.0
        v0 = self.params.get("SIM_BATT_VOLTAGE", 12.6)
        return self.battery_v / v0 * 50.0 * thr * thr if v0 > 0 else 0.0

    @property
    def battery_consumed_mah(self) -> float:
        return self._consumed_mah

    @property
    def battery_remaining_pct(self) -> int:
        cap = self._capacity_mah()
        if cap <= 0:
            return -1
        return max(0, min(100, int(round(100.0 * (1.0 - self._consumed_mah / cap)))))

    def _drain(self, dt_s: float) -> None:
        cap = self._capacity_mah()
        if cap <= 0 or not self._armed:
            return                        # no capacity set (the default): nothing to count, no cost per tick
        self._consumed_mah += self.battery_a * dt_s / 3.6
        if self._batt_fs or not self._s.airborne:
            return
        left = cap - self._consumed_mah
        if self._ap:
            low = self.params.get("BATT_LOW_MAH", 0.0)
            if low <= 0 or left >= low:
                return
            self._batt_fs = True
            # AP_BattMonitor: "Battery 1 is low"; Plane::handle_battery_failsafe acts on FS_LOW_ACT
            self._text(f"Battery 1 is low {self.battery_v:.2f}V used {self._consumed_mah:.0f} mAh", severity=2)
            act = int(self.params.get("BATT_FS_LOW_ACT", 0.0))
            if act == 2 and self.jump_to_landing_sequence() is not None:
                return                    # Failsafe_Action_Land: AUTO at the landing sequence
            if act in (1, 2):
                self._set_mode("RTL", announce=True)
                self._enter_rtl()
            return
        frac = left / cap
        if frac > self.params.get("BAT_CRIT_THR", 0.07):
            return
        self._batt_fs = True
        self._text("Critical battery level", severity=2)
        if int(self.params.get("COM_LOW_BAT_ACT", 0.0)) in (2, 3):
            self._set_mode("RTL", announce=True)

    # ------------------------------------------------------------------ internals
    _k_tas = 1.0

    def _emit(self, e: Event) -> None:
        self._events.append(e)

    def _text(self, text: str, severity: int = 6) -> None:
        self._emit(Event("text", severity=severity, text=text))

    def _set_mode(self, mode: str, *, announce: bool) -> None:
        if mode != self._mode:
            self._mode = mode
            if announce:
                self._emit(Event("mode", text=mode))

    def _cruise_eas(self) -> float:
        return self.params["AIRSPEED_CRUISE"] if self._ap else self.params["FW_AIRSPD_TRIM"]

    def _eas2tas(self, rel_alt_m: float) -> float:
        return eas2tas_air(self.home_alt_amsl_m + rel_alt_m, self._limits.air_temp_c)

    def _earth(self) -> str:
        """The world's geodesy: ArduPilot SITL's sphere with SIM_EARTH_SITL (like with like with
        SITL logs), else WGS-84, the real earth."""
        return "ardupilot" if self._ap and self.params.get("SIM_EARTH_SITL", 0.0) else "wgs84"

    def _period(self) -> float:
        return self.params["NAVL1_PERIOD"] if self._ap else self.params["NPFG_PERIOD"]

    def _damping(self) -> float:
        return self.params["NAVL1_DAMPING"] if self._ap else self.params["NPFG_DAMPING"]

    def _roll_limit_rad(self) -> float:
        return math.radians(self.params["ROLL_LIMIT_DEG"] if self._ap else self.params["FW_R_LIM"])

    def _eas_cmd(self) -> float:
        s = self._s
        if not self._armed:
            return 0.0
        if not s.airborne and self._nav.kind != "takeoff":
            return 0.0
        return self._eas_cmd_cached

    _eas_cmd_cached = 0.0

    def _default_radius(self) -> tuple[float, int]:
        r = self.params["WP_LOITER_RAD"] if self._ap else self.params["NAV_LOITER_RAD"]
        return abs(r), (-1 if r < 0 else 1)

    def _rel_alt(self, it: SimItem) -> float:
        if it.frame in (0, 5) or (self._ap and it.frame == 2):
            return it.z - self.home_alt_amsl_m       # AMSL (ArduPilot reads frame 2 as absolute)
        return it.z                                   # 3/6 relative; 10/11 terrain: flat field

    def _has_mission(self) -> bool:
        return len(self._mission) > self.first_seq

    def _item_pos(self, seq: int) -> tuple[float, float, float]:
        p = self._enu[seq]
        if p is None:                                  # no position: here, at the item's altitude
            return self._s.east_m, self._s.north_m, self._rel_alt(self._mission[seq])
        return p

    def _enter_hold_here(self) -> None:
        r, d = self._default_radius()
        s = self._s
        if not s.airborne:
            self._nav = _Nav("ground")
            return
        self._set_loiter(s.east_m, s.north_m, r, d, s.up_m)

    def _enter_rtl(self) -> None:
        if not self._s.airborne:
            self._nav = _Nav("ground")
            return
        if self._ap and int(self.params.get("RTL_AUTOLAND", 0.0)) == 2 \
                and self.jump_to_landing_sequence() is not None:
            # ModeRTL::_enter with RTL_AUTOLAND 2: straight to the mission's landing sequence, in
            # AUTO (ArduPlane SITL: "Battery 1 is low", RTL, then AUTO "Landing sequence start")
            self._text("Landing sequence start")
            return
        r, d = self._default_radius()
        alt = self.params["RTL_ALTITUDE"] if self._ap else self.params["RTL_RETURN_ALT"]
        self._set_loiter(0.0, 0.0, r, d, alt)

    def _set_loiter(self, e: float, n: float, radius_m: float, direction: int, alt_m: float,
                    seq: int = -1) -> _Nav:
        nav = _Nav("loiter", seq)
        nav.c_e, nav.c_n = e, n
        nav.radius_m = radius_m
        nav.direction = direction
        nav.alt_m = alt_m
        self._alt_target_m = alt_m
        self._nav = nav
        return nav

    # --- mission sequencing
    def _start_at(self, seq: int) -> None:
        """Begin executing at seq (following jumps, running DO items per personality)."""
        guard = 0
        while guard < 1000:
            guard += 1
            if seq >= len(self._mission):
                self._mission_end()
                return
            it = self._mission[seq]
            if it.command == CMD_DO_JUMP:
                target = self._jump(seq, it)
                if target is not None:
                    seq = target
                    continue
                seq += 1
                continue
            if it.command >= NAV_CMD_LIMIT:            # DO_* / CONDITION_* before a NAV item
                if not self._ap:
                    self._set_current(seq)
                self._run_do(it)
                self._emit(Event("reached", seq=seq))
                seq += 1
                continue
            if self._begin_nav(seq, it):
                if self._ap and it.command == CMD_NAV_TAKEOFF:
                    # SITL runs the DO items after a take-off when the take-off completes (it
                    # reports item 2 reached then, never at the start): they are run as the
                    # items before the next NAV item
                    self._do_done_upto = seq
                elif self._ap:                          # ArduPlane runs the next DO items now
                    k = seq + 1
                    while k < len(self._mission) and self._mission[k].command >= NAV_CMD_LIMIT \
                            and self._mission[k].command != CMD_DO_JUMP:
                        self._run_do(self._mission[k])
                        # verify_command_callback reports a completed DO item too (it
                        # completes at once): SITL reports item 2, not the take-off, after it
                        self._emit(Event("reached", seq=k))
                        k += 1
                    self._do_done_upto = k - 1
                else:
                    self._do_done_upto = seq
                return
            seq += 1                                    # skipped (unsupported / instant) item
        self._mission_end()

    def _jump(self, seq: int, it: SimItem) -> int | None:
        repeat = int(it.param2)
        left = self._jump_left.get(seq, repeat)
        if repeat >= 0 and left <= 0:
            return None
        if repeat >= 0:
            self._jump_left[seq] = left - 1
        target = int(it.param1)
        if not 0 <= target < len(self._mission) or (self._ap and target == 0):
            return None
        return target

    def _set_current(self, seq: int) -> None:
        if seq != self._current_seq:
            self._current_seq = seq
        self._emit(Event("current", seq=seq))

    def _run_do(self, it: SimItem) -> None:
        if it.command == CMD_DO_CHANGE_SPEED:
            self.change_speed(int(it.param1), it.param2, it.param3)

    def _begin_nav(self, seq: int, it: SimItem) -> bool:
        """Start a NAV item. False if the item completes at once (the caller moves on)."""
        cmd = it.command
        ap = self._ap
        s = self._s
        self._set_current(seq)
        if ap:
            self._text(f"Mission: {seq} {_AP_NAMES.get(cmd, str(cmd))}")
        if cmd == CMD_NAV_TAKEOFF:
            nav = _Nav("takeoff", seq)
            nav.alt_m = self._rel_alt(it)
            nav.a_e, nav.a_n = s.east_m, s.north_m
            if ap or self._enu[seq] is None:            # ArduPlane: climb on the current heading
                nav.b_e = s.east_m + 10000.0 * math.cos(s.psi_rad)
                nav.b_n = s.north_m + 10000.0 * math.sin(s.psi_rad)
            else:                                       # PX4: toward the item's position
                nav.b_e, nav.b_n, _ = self._item_pos(seq)
            if s.airborne and s.up_m >= nav.alt_m:
                return self._complete_now(seq)
            self._alt_target_m = nav.alt_m
            self._nav = nav
            return True
        if not s.airborne:
            self._nav = _Nav("ground", seq)             # waits on the ground (no takeoff item)
            return True
        if cmd == CMD_NAV_WAYPOINT:
            nav = _Nav("line", seq)
            nav.a_e, nav.a_n = self._prev_e, self._prev_n
            nav.b_e, nav.b_n, nav.alt_m = self._item_pos(seq)
            if ap:
                # ArduPlane keeps p2 as the acceptance radius, whole metres up to 255
                # (AP_Mission: LOWBYTE of p1); verify_nav_wp uses it instead of turn_distance()
                nav.accept_m = float(min(255, max(0, int(it.param2))))
                # setup_alt_slope() in AUTO: above 20 m (or descending) the altitude changes
                # linearly along the leg from the previous waypoint's, unless by < ALT_SLOPE_MIN
                slope_min = self.params.get("ALT_SLOPE_MIN", 15.0)      # <= 0: never sloped
                if self._mode == "AUTO" and (s.up_m > 20.0 or nav.alt_m < s.up_m) and \
                        slope_min > 0.0 and abs(nav.alt_m - self._prev_alt_m) >= slope_min:
                    nav.slope_from_m = self._prev_alt_m
            if math.hypot(nav.b_e - nav.a_e, nav.b_n - nav.a_n) < 1.0:
                nav.a_e, nav.a_n = s.east_m, s.north_m
            nxt = self._next_nav_pos(seq)
            # setup_turn_angle(): the next leg's course is the bearing to the next NAV item's
            # location, whatever the item (a loiter's centre too: AP_Mission::
            # get_next_ground_course_cd); 90 deg when there is none
            if nxt is not None and self._mission[seq + 1:] and \
                    self._next_nav_cmd(seq) not in (CMD_NAV_DELAY, None):
                h1 = math.atan2(nav.b_n - nav.a_n, nav.b_e - nav.a_e)
                h2 = math.atan2(nxt[1] - nav.b_n, nxt[0] - nav.b_e)
                nav.turn_angle_deg = abs(math.degrees(_wrap_pi(h2 - h1)))
            self._alt_target_m = nav.alt_m
            self._nav = nav
            return True
        if cmd in (CMD_NAV_LOITER_UNLIM, CMD_NAV_LOITER_TURNS, CMD_NAV_LOITER_TIME,
                   CMD_NAV_LOITER_TO_ALT):
            if cmd == CMD_NAV_LOITER_TURNS and not ap:
                self._text(f"Mission item {seq}: LOITER_TURNS unsupported", 4)
                return self._complete_now(seq)
            e, n, alt = self._item_pos(seq)
            r, d = self._loiter_radius_dir(it)
            nav = self._set_loiter(e, n, r, d, alt, seq)
            nav.hold = {CMD_NAV_LOITER_UNLIM: "unlim", CMD_NAV_LOITER_TURNS: "turns",
                        CMD_NAV_LOITER_TIME: "time", CMD_NAV_LOITER_TO_ALT: "alt"}[cmd]
            nav.hold_value = it.param1
            nav.xtrack = (it.param4 > 0.0) if cmd != CMD_NAV_LOITER_UNLIM else False
            if ap:
                nav.force_heading = True                # ArduPlane always waits for the heading
            else:
                nav.force_heading = (it.param1 if cmd == CMD_NAV_LOITER_TO_ALT
                                     else it.param2) != 0.0
            return True
        if cmd == CMD_NAV_RETURN_TO_LAUNCH:
            self._enter_rtl()
            self._nav.seq = seq
            self._nav.hold = "rtl"
            return True
        if cmd == CMD_NAV_LAND:
            nav = _Nav("land", seq)
            nav.a_e, nav.a_n = self._prev_e, self._prev_n
            nav.b_e, nav.b_n, _alt = self._item_pos(seq)
            nav.alt_m = 0.0
            # both autopilots glide from the previous waypoint's altitude to the landing point
            # (ArduPlane AP_Landing_Slope: slope = (prev_WP alt - land alt) / distance; PX4
            # FixedwingPositionControl: the glide slope from the approach waypoint)
            nav.slope_from_m = self._prev_alt_m
            self._nav = nav
            return True
        if cmd == CMD_NAV_DELAY:
            if ap and self._armed:
                return self._complete_now(seq)          # ArduPlane: "don't delay while armed"
            r, d = self._default_radius()
            nav = self._set_loiter(s.east_m, s.north_m, r, d, s.up_m, seq)
            nav.hold = "delay"
            nav.hold_value = it.param1
            nav.t_start_s = self.time_s
            return True
        return self._complete_now(seq)                  # unknown NAV command: skipped

    def _complete_now(self, seq: int) -> bool:
        self._emit(Event("reached", seq=seq))
        return False

    def _loiter_radius_dir(self, it: SimItem) -> tuple[float, int]:
        cmd = it.command
        dr, dd = self._default_radius()
        if self._ap:
            if cmd == CMD_NAV_LOITER_TIME:              # "no room for radius": WP_LOITER_RAD
                return dr, (-1 if it.param3 < 0.0 else dd)
            raw = it.param2 if cmd == CMD_NAV_LOITER_TO_ALT else it.param3
            if abs(raw) <= 1.0:
                return dr, (-1 if raw < 0.0 else dd)
            return abs(raw), (-1 if raw < 0.0 else 1)
        raw = it.param2 if cmd == CMD_NAV_LOITER_TO_ALT else it.param3
        if raw == 0.0:
            return dr, dd
        return abs(raw), (-1 if raw < 0.0 else 1)

    def _nav_finished(self) -> None:
        """The current NAV item is complete: report it and move on."""
        nav = self._nav
        seq = nav.seq
        self._emit(Event("reached", seq=seq))
        if nav.kind == "loiter" and nav.xtrack:
            self._prev_e, self._prev_n = self._s.east_m, self._s.north_m
        elif nav.kind == "loiter":
            self._prev_e, self._prev_n = nav.c_e, nav.c_n
        elif nav.kind in ("line", "land"):
            self._prev_e, self._prev_n = nav.b_e, nav.b_n
        else:
            self._prev_e, self._prev_n = self._s.east_m, self._s.north_m
        # prev_WP_loc's altitude: the item's for a waypoint or loiter, else where the aircraft is
        self._prev_alt_m = nav.alt_m if nav.kind in ("line", "loiter") else self._s.up_m
        self._start_at(max(self._do_done_upto, seq) + 1)

    def _mission_end(self) -> None:
        if self._ap:
            self._text("Mission complete, changing mode to RTL")
            self._set_mode("RTL", announce=True)
            self._enter_rtl()
        else:
            self._text("Mission finished, loitering")
            self._enter_hold_here()

    def _next_nav_cmd(self, after: int) -> int | None:
        for it in self._mission[after + 1:]:
            if it.command < NAV_CMD_LIMIT:
                return it.command
            if it.command == CMD_DO_JUMP:
                return None
        return None

    def _next_nav_pos(self, after: int) -> tuple[float, float] | None:
        k = after + 1
        guard = 0
        while k < len(self._mission) and guard < 1000:
            guard += 1
            it = self._mission[k]
            if it.command == CMD_DO_JUMP:
                t = int(it.param1)
                left = self._jump_left.get(k, int(it.param2))
                if 0 <= t < len(self._mission) and (int(it.param2) < 0 or left > 0):
                    k = t
                    continue
            elif it.command < NAV_CMD_LIMIT and self._enu[k] is not None:
                return self._enu[k][0], self._enu[k][1]
            k += 1
        return None

    def _sync_limits(self) -> None:
        """The SIM_* parameters (settable over PARAM_SET) are the airframe's physics."""
        k = self.params.get("SIM_TURN_EFF", self._base_limits.turn_efficiency)
        vref = self.params.get("SIM_TURN_EFF_VREF", 0.0)
        s = getattr(self, "_s", None)        # None while the aircraft is being built
        if vref > 0.0 and s is not None and s.tas_mps > 1.0:
            # to 1e-4: the limits are rebuilt only when it changes
            k = round(turn_efficiency_at(s.tas_mps, min(max(k, 0.05), 1.0), vref), 4)
        t = self.params.get("SIM_AIR_TEMP_C", self._base_limits.air_temp_c)
        # ArduPlane's roll controller time constant is the closed-loop roll lag
        tau = self.params.get("RLL2SRV_TCONST", self._base_limits.roll_tau_s) if self._ap \
            else self._base_limits.roll_tau_s
        if k != self._limits.turn_efficiency or t != self._limits.air_temp_c or tau != self._limits.roll_tau_s:
            if not 0.05 <= k <= 1.0:
                k = min(max(k, 0.05), 1.0)
            self._limits = replace(self._base_limits, turn_efficiency=k, air_temp_c=t,
                                   roll_tau_s=min(max(tau, 0.05), 2.0))

    # --- the 10 Hz loop
    def _nav_tick(self) -> None:
        s = self._s
        self._sync_limits()
        self._gusts.update(NAV_DT_S)
        p = self.params
        if p.get("SIM_PITOT_SITL", 0.0):
            # ArduPilot SITL's simulated pitot divides by EAS2TAS twice (SIM_Aircraft::
            # update_eas_airspeed, then SITL_State::_update_airspeed), with the 1976 standard
            # atmosphere at the aircraft's altitude: SITL flies target * EAS2TAS^2 true airspeed.
            # Only for comparing with SITL logs like with like; real air is the default.
            self._k_tas = eas2tas_isa(self.home_alt_amsl_m + s.up_m) ** 2
        else:
            self._k_tas = self._eas2tas(s.up_m)
        # a pitot that reads (1 + err) low: the autopilot holds its airspeed target, the air
        # moves past (1 + err) faster (a common speed error, e.g. ARSPD_RATIO off)
        self._k_tas *= 1.0 + p.get("SIM_ARSPD_ERR", 0.0)
        if self._ap and not self._armed and self.time_s >= p.get("SIM_ORIGIN_S", 20.0):
            self._field_elev_m = self.home_alt_amsl_m  # GPS origin known while still disarmed
        eas_t = self._eas_target
        if self._ap and p.get("MIN_GROUNDSPD", 0.0) > 0.0 and s.airborne:
            # TECS: at least the measured airspeed plus the ground-speed deficit
            deficit = p["MIN_GROUNDSPD"] - math.hypot(s.vel_east_mps, s.vel_north_mps)
            eas_t = min(max(eas_t, s.eas_mps + deficit / self._k_tas), p["AIRSPEED_MAX"])
        self._eas_cmd_cached = eas_t
        nav = self._nav
        kind = nav.kind
        lat_acc = 0.0
        if kind == "loiter":
            lat_acc = self._loiter_tick(nav)
        elif kind == "line":
            lat_acc = gd.l1_waypoint(s.east_m, s.north_m, s.vel_east_mps, s.vel_north_mps,
                                     nav.a_e, nav.a_n, nav.b_e, nav.b_n,
                                     self._period(), self._damping())
            if nav.slope_from_m is not None:
                # set_target_altitude_proportion(): next alt - offset * (1 - wp_proportion)
                abx, aby = nav.b_e - nav.a_e, nav.b_n - nav.a_n
                ab2 = abx * abx + aby * aby
                prop = ((s.east_m - nav.a_e) * abx + (s.north_m - nav.a_n) * aby) / ab2 if ab2 > 1.0 else 1.0
                prop = min(1.0, max(0.0, prop))
                self._alt_target_m = nav.alt_m - (nav.alt_m - nav.slope_from_m) * (1.0 - prop)
            if self._mode == "AUTO" and self._wp_reached(nav):
                self._nav_finished()
        elif kind == "takeoff":
            lat_acc = self._takeoff_tick(nav)
        elif kind == "land":
            lat_acc = self._land_tick(nav)
        self._bank_cmd = gd.roll_for_lateral_accel_rad(lat_acc, self._roll_limit_rad()) \
            if s.airborne else 0.0
        if kind != "takeoff":
            climb_max = p.get("TECS_CLMB_MAX", p.get("FW_T_CLMB_R_SP", p.get("FW_T_CLMB_MAX", 5.0)))
            sink_max = p.get("TECS_SINK_MAX", p.get("FW_T_SINK_MAX", 5.0))
            # PX4 flies a mission's height changes at its target rates; its landing keeps the
            # glide slope's own (up to FW_T_SINK_MAX)
            sink = sink_max if kind == "land" else p.get("FW_T_SINK_R_SP", sink_max)
            c = 0.2 * (self._alt_target_m - s.up_m)      # TECS-like 5 s height time constant
            self._climb_cmd = min(max(c, -sink), climb_max)
            if kind == "land":
                self._climb_cmd = self._land_climb_mps(nav, sink_max)

    def _takeoff_tick(self, nav: _Nav) -> float:
        """Full-throttle roll, rotate at 85 % of cruise, climb at the airframe's full-throttle
        rate (not TECS_CLMB_MAX) on the take-off line: ArduPlane SITL's logs take ~10 s to 60 m."""
        s = self._s
        if not self._armed:
            self._climb_cmd = 0.0
            return 0.0
        if self._ap:
            # full throttle until the take-off completes: faster than cruise in the climb-out
            # (TECS settles back to the cruise airspeed afterwards, speed_tau_s)
            self._eas_cmd_cached = self.params.get("SIM_TKOFF_SPEED_RATIO", 1.0) * self._cruise_eas()
            if nav.t_start_s < 0.0:
                nav.t_start_s = self.time_s
            if not s.airborne and self.time_s - nav.t_start_s < self.params.get("SIM_TKOFF_ROLL_DELAY_S", 0.0):
                self._eas_cmd_cached = 0.0
        if not s.airborne:
            if s.eas_mps >= 0.85 * self._cruise_eas():
                s.airborne = True                      # rotate
            self._climb_cmd = 0.0
            return 0.0
        self._climb_cmd = self._limits.climb_max_mps
        if self._ap and s.climb_mps < self._climb_cmd:
            # the rotation pitches the aircraft up far faster than TECS would change its climb
            # (ArduPlane SITL; PX4's take-off is slower still, not calibrated)
            s.climb_mps = min(self._climb_cmd, s.climb_mps + self._limits.rotate_accel_mps2 * NAV_DT_S)
        if s.up_m >= nav.alt_m:
            if self._ap:
                self._text(f"Takeoff complete at {s.up_m:.2f}m")
            self._alt_target_m = nav.alt_m
            self._nav_finished()
            return 0.0
        return gd.l1_waypoint(s.east_m, s.north_m, s.vel_east_mps, s.vel_north_mps,
                              nav.a_e, nav.a_n, nav.b_e, nav.b_n, self._period(), self._damping())

    def _land_tick(self, nav: _Nav) -> float:
        s = self._s
        if s.up_m <= 0.0:
            s.up_m = 0.0
            s.airborne = False
            s.climb_mps = 0.0
            self._emit(Event("landed", seq=nav.seq))
            self._emit(Event("reached", seq=nav.seq))
            self._armed = False
            self._emit(Event("disarmed"))
            self._nav = _Nav("ground", nav.seq)
            return 0.0
        return gd.l1_waypoint(s.east_m, s.north_m, s.vel_east_mps, s.vel_north_mps,
                              nav.a_e, nav.a_n, nav.b_e, nav.b_n, self._period(), self._damping())

    def _land_climb_mps(self, nav: _Nav, sink_max: float) -> float:
        """The glide slope from the previous waypoint's altitude to the touchdown point: its
        sink rate at the present ground speed plus a 5 s correction toward the slope; the slope
        goes on below ground past the point, so the aircraft touches down on it, not short."""
        s = self._s
        abx, aby = nav.b_e - nav.a_e, nav.b_n - nav.a_n
        ab = math.hypot(abx, aby)
        h0 = nav.slope_from_m if nav.slope_from_m is not None else s.up_m
        if ab < 1.0 or h0 <= 0.0:
            return -min(sink_max, 2.0)
        along = ((s.east_m - nav.a_e) * abx + (s.north_m - nav.a_n) * aby) / ab
        target = h0 * (1.0 - along / ab)
        gs = math.hypot(s.vel_east_mps, s.vel_north_mps)
        c = -h0 / ab * gs + 0.2 * (target - s.up_m)
        return min(max(c, -sink_max), 0.0)

    def jump_to_landing_sequence(self) -> int | None:
        """MAV_CMD_DO_LAND_START: the DO_LAND_START item nearest the aircraft made current, in
        AUTO (ArduPilot AP_Mission::jump_to_landing_sequence / get_landing_sequence_start: the
        distance to the item's location, or to the next NAV item's when it has none); None when
        the mission has no DO_LAND_START. PX4 (Navigator::run, VEHICLE_CMD_DO_LAND_START):
        MISSION_START from its mission.land_start_index, here only a DO_LAND_START item (newer
        PX4 also takes a landing pattern's start without one; not modelled)."""
        best, best_d = None, None
        for k, it in enumerate(self._mission):
            if it.command != CMD_DO_LAND_START or (self._ap and k == 0):
                continue
            pos = self._enu[k] if self._enu[k] is not None else self._next_nav_pos(k)
            if pos is None:
                continue
            d = math.hypot(pos[0] - self._s.east_m, pos[1] - self._s.north_m)
            if best_d is None or d < best_d:
                best, best_d = k, d
        if best is None:
            return None
        self._jump_left = {}
        self._current_seq = best
        self._set_mode("AUTO", announce=False)
        self._start_at(best)
        return best

    def _wp_reached(self, nav: _Nav) -> bool:
        s = self._s
        de, dn = nav.b_e - s.east_m, nav.b_n - s.north_m
        dist = math.hypot(de, dn)
        gs = math.hypot(s.vel_east_mps, s.vel_north_mps)
        l1 = gd.l1_distance_m(self._period(), self._damping(), max(gs, 0.1))
        if self._ap and nav.accept_m > 0.0:
            acc = nav.accept_m                            # the item's own acceptance radius
        elif self._ap:
            # turn_distance(): WP_RADIUS * EAS2TAS^2 (the autopilot's estimate), at most L1,
            # shrunk linearly for turns under 90 degrees
            k2 = eas2tas_isa(s.up_m + self._field_elev_m) ** 2
            acc = min(self.params["WP_RADIUS"] * k2, l1)
            if nav.turn_angle_deg < 90.0:
                acc *= nav.turn_angle_deg / 90.0
        else:
            acc = max(self.params["NAV_ACC_RAD"], l1)
            if abs(s.up_m - nav.alt_m) > self.params.get("NAV_FW_ALT_RAD", math.inf):
                return False          # PX4: not at its height yet, it comes round again
        if dist <= acc:
            return True
        abx, aby = nav.b_e - nav.a_e, nav.b_n - nav.a_n
        ab = math.hypot(abx, aby)
        if ab < 1e-6:
            return False
        return (s.east_m - nav.b_e) * abx + (s.north_m - nav.b_n) * aby > 0.0   # past finish line

    def _loiter_tick(self, nav: _Nav) -> float:
        s = self._s
        aim = self.loiter_aim_radius_m(nav.radius_m)
        lat_acc, on_circle = gd.l1_loiter(s.east_m, s.north_m, s.vel_east_mps, s.vel_north_mps,
                                          nav.c_e, nav.c_n, aim, nav.direction,
                                          self._period(), self._damping())
        # laps: swept bearing from the centre, counted from the first tick on the circle
        bearing = math.atan2(s.north_m - nav.c_n, s.east_m - nav.c_e)
        if nav.on_circle:
            nav.sum_deg += math.degrees(_wrap_pi(bearing - nav.last_bearing)) * -nav.direction
        elif on_circle:
            nav.on_circle = True
            nav.sum_deg = 0.0
            if nav.t_start_s < 0.0:
                nav.t_start_s = self.time_s
        nav.last_bearing = bearing
        if self._mode == "AUTO" and nav.seq >= 0:
            self._loiter_verify(nav)
        return lat_acc

    def _loiter_verify(self, nav: _Nav) -> None:
        s = self._s
        hold = nav.hold
        if hold == "unlim":
            return
        if hold == "rtl":                                 # mission RTL item: done once circling
            if nav.on_circle:
                self._nav_finished()
            return
        if not nav.exiting:
            if hold == "delay":
                if self.time_s - nav.t_start_s >= nav.hold_value:
                    self._nav_finished()
                return
            if not nav.on_circle:
                return
            if hold == "turns":
                done = nav.sum_deg > 360.0 * max(nav.hold_value, 0.0) and nav.sum_deg > 0.0
            elif hold == "time":
                done = self.time_s - nav.t_start_s >= nav.hold_value
            else:                                         # "alt"
                done = abs(s.up_m - nav.alt_m) < 5.0
            if not done:
                return
            nav.exiting = True
            nav.sum_deg = 0.0                             # the exit window counts laps from here
        target = self._next_nav_pos(max(self._do_done_upto, nav.seq))
        if target is None:
            self._nav_finished()
            return
        te, tn = target
        d_centre = math.hypot(te - nav.c_e, tn - nav.c_n)
        r = nav.radius_m
        if self._ap:
            # ModeLoiter::isHeadingLinedUp: the aircraft projected onto the circle L1 aims at
            # (loiter_radius()), the circle's tangent there against the bearing from that point to
            # the next waypoint; 10 deg, widening 10 deg per further full circle
            a = self.loiter_aim_radius_m(r)
            de, dn = s.east_m - nav.c_e, s.north_m - nav.c_n
            dp = math.hypot(de, dn)
            if a <= 0.0 or d_centre <= 0.0 or dp <= 0.0:
                self._nav_finished()
                return
            pe, pn = nav.c_e + de / dp * a, nav.c_n + dn / dp * a
            turn = -float(nav.direction)      # ENU sense: ArduPilot's loiter direction is +1 CW
            if d_centre >= a:
                bearing = math.atan2(tn - pn, te - pe)
            else:       # target inside the circle: the first crossing's tangent (segment angle)
                seg = 2.0 * math.asin(min(1.0, (a - d_centre) / (2.0 * a)))
                bearing = math.atan2(tn - nav.c_n, te - nav.c_e) + (math.pi / 2 - seg) * turn
            tangent = math.atan2(dn, de) + math.pi / 2 * turn
            window = 10.0 + 10.0 * math.floor(abs(nav.sum_deg) / 360.0)
            if abs(math.degrees(_wrap_pi(bearing - tangent))) <= window:
                self._nav_finished()
            return
        else:
            if not nav.force_heading or d_centre <= 1.2 * r:
                self._nav_finished()
                return
            window = 10.0
        if s.vel_east_mps == 0.0 and s.vel_north_mps == 0.0:
            return
        course = math.atan2(s.vel_north_mps, s.vel_east_mps)
        bearing = math.atan2(tn - s.north_m, te - s.east_m)
        if abs(math.degrees(_wrap_pi(bearing - course))) <= window:
            self._nav_finished()
