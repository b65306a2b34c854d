"""Point-mass fixed-wing kinematics: a Dubins aircraft with bank, climb and speed limits, in wind.

Frame: the paper's local frame, ENU metres from home (x east, y north, z up); the air-relative
heading ``psi_rad`` is counter-clockwise from east. Bank is positive right wing down (a right,
i.e. clockwise, turn), as autopilots report roll.

The model, integrated with a fixed explicit step (deterministic, no I/O, plain floats for speed):

- bank follows the autopilot's demand through a first-order lag (``roll_tau_s``) and a bank-rate
  limit, clipped to the bank limit;
- the air-relative heading turns at  psi_dot = -k * g * tan(bank) / V_tas, where k is the
  ``turn_efficiency``: the fraction of the lift's horizontal component that actually curves the
  path. k = 1 is a perfectly coordinated turn; ArduPlane SITL's default plane flies with k ~ 0.75
  (measured from its logs: the centripetal acceleration V^2/r is 0.75 * g * tan(roll) at 14-26
  deg of bank), which is what makes L1's circle law settle outside the commanded radius;
- equivalent airspeed moves toward its target at ``accel_mps2`` at most; true airspeed is
  EAS * sqrt(rho0 / rho) in the simulated atmosphere;
- climb rate follows the demand with a vertical-acceleration limit and the climb/sink limits;
- ground velocity = air velocity + wind (steady wind plus the gust state supplied by the caller).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from convoy_mav.planner.l1 import roll_step

G_MPS2 = 9.80665
RHO0_KGM3 = 1.225              # ISA sea-level density
R_AIR = 287.053                # specific gas constant of dry air, J/(kg K)


def isa_pressure_pa(alt_amsl_m: float) -> float:
    """ISA troposphere pressure at a geopotential altitude (valid below 11 km)."""
    return 101325.0 * (1.0 - 2.25577e-5 * alt_amsl_m) ** 5.25588


def isa_density_kgm3(alt_amsl_m: float) -> float:
    """ISA (1976 standard atmosphere) troposphere density."""
    return RHO0_KGM3 * (1.0 - 2.25577e-5 * alt_amsl_m) ** 4.25588


def eas2tas_isa(alt_amsl_m: float) -> float:
    """EAS -> TAS factor of the standard atmosphere (what an autopilot computes from altitude)."""
    return math.sqrt(RHO0_KGM3 / isa_density_kgm3(alt_amsl_m))


def eas2tas_air(alt_amsl_m: float, air_temp_c: float) -> float:
    """EAS -> TAS factor of the simulated air: ISA pressure at that altitude, at a set temperature.

    ArduPilot SITL's air is ISA pressure at about 30 degC (its logs: 933.7 hPa and 30.5 degC at
    684 m, and 23.51 m/s ground speed in calm air for 22.0 m/s EAS, a factor of 1.0686).
    """
    rho = isa_pressure_pa(alt_amsl_m) / (R_AIR * (air_temp_c + 273.15))
    return math.sqrt(RHO0_KGM3 / rho)


@dataclass(frozen=True)
class AirframeLimits:
    """Physical limits of the airframe (not autopilot tuning)."""

    max_bank_deg: float = 65.0          # airframe bank limit (the autopilot's is lower)
    max_roll_rate_dps: float = 90.0     # bank-rate limit
    roll_tau_s: float = 0.5             # closed-loop roll time constant (ArduPlane RLL2SRV_TCONST)
    climb_max_mps: float = 10.0         # at full throttle (ArduPlane SITL's take-off climb)
    sink_max_mps: float = 10.0
    vert_accel_mps2: float = 5.0         # SITL levels off its 10 m/s take-off climb within 10 m
    rotate_accel_mps2: float = 20.0     # take-off rotation: SITL's climb rate 1 -> 10 m/s in 0.4 s
    accel_mps2: float = 2.0             # airspeed change limit in flight
    speed_tau_s: float = 4.0            # in flight, airspeed approaches its target first-order, and
    speed_up_mps2: float = 1.0          # speeds up at most this fast: SITL's TECS took 8-10 s for
                                        # DO_CHANGE_SPEED steps of 4-8 m/s (sitl_tests/data/arduplane)
    speed_tau_climb_s: float = 12.0     # while climbing: SITL's TECS kept +1 m/s over its target for
                                        # 15 s in the climb after the take-off (single-field0)
    ground_accel_mps2: float = 7.0      # take-off roll at full throttle (SITL: 0-15 m/s in 2 s)
    turn_efficiency: float = 0.748      # k above; 1.0 = coordinated turn
    air_temp_c: float = 30.0            # simulated air temperature (SITL-like)


class Gusts:
    """Seeded first-order Gauss-Markov gusts, one state per horizontal axis (east, north).

    Each axis has standard deviation ``sigma_mps`` and correlation time ``tau_s``; the same seed
    gives the same gust history for the same update steps.
    """

    __slots__ = ("sigma_mps", "tau_s", "east_mps", "north_mps", "_rng")

    def __init__(self, sigma_mps: float, seed: int, tau_s: float = 4.0):
        self.sigma_mps = float(sigma_mps)
        self.tau_s = float(tau_s)
        self._rng = random.Random(seed)
        if self.sigma_mps > 0.0:
            self.east_mps = self._rng.gauss(0.0, self.sigma_mps)
            self.north_mps = self._rng.gauss(0.0, self.sigma_mps)
        else:
            self.east_mps = 0.0
            self.north_mps = 0.0

    def update(self, dt_s: float) -> None:
        if self.sigma_mps <= 0.0:
            return
        a = math.exp(-dt_s / self.tau_s)
        b = self.sigma_mps * math.sqrt(1.0 - a * a)   # keeps the stationary variance sigma^2
        self.east_mps = a * self.east_mps + b * self._rng.gauss(0.0, 1.0)
        self.north_mps = a * self.north_mps + b * self._rng.gauss(0.0, 1.0)


class DubinsState:
    """Mutable aircraft state, advanced in place by ``advance`` (one object per aircraft)."""

    __slots__ = ("east_m", "north_m", "up_m", "psi_rad", "bank_rad", "eas_mps", "tas_mps",
                 "climb_mps", "vel_east_mps", "vel_north_mps", "airborne")

    def __init__(self, *, east_m: float = 0.0, north_m: float = 0.0, up_m: float = 0.0,
                 psi_rad: float = 0.0, eas_mps: float = 0.0, tas_mps: float = 0.0,
                 airborne: bool = False):
        self.east_m = east_m
        self.north_m = north_m
        self.up_m = up_m
        self.psi_rad = psi_rad
        self.bank_rad = 0.0
        self.eas_mps = eas_mps
        self.tas_mps = tas_mps
        self.climb_mps = 0.0
        self.vel_east_mps = tas_mps * math.cos(psi_rad)
        self.vel_north_mps = tas_mps * math.sin(psi_rad)
        self.airborne = airborne


def advance(s: DubinsState, lim: AirframeLimits, dt_s: float, *, bank_cmd_rad: float,
            climb_cmd_mps: float, eas_cmd_mps: float, eas2tas: float,
            wind_east_mps: float, wind_north_mps: float, tecs_paced: bool = True) -> None:
    """One explicit integration step of ``dt_s`` seconds (the caller keeps dt fixed).
    tecs_paced: in flight the airspeed follows its target at TECS's pace (speed_tau_s,
    speed_up_mps2, measured on ArduPlane SITL); False: at the airframe's acceleration limit alone
    (full throttle in a take-off; autopilots not calibrated for it)."""
    # bank: first-order response, rate- and angle-limited
    max_bank = math.radians(lim.max_bank_deg)
    if bank_cmd_rad > max_bank:
        bank_cmd_rad = max_bank
    elif bank_cmd_rad < -max_bank:
        bank_cmd_rad = -max_bank
    s.bank_rad = roll_step(s.bank_rad, bank_cmd_rad, dt_s, lim.roll_tau_s, lim.max_roll_rate_dps)

    # speed: acceleration-limited approach to the target EAS
    dv = eas_cmd_mps - s.eas_mps
    step = (lim.accel_mps2 if s.airborne else lim.ground_accel_mps2) * dt_s
    if s.airborne and tecs_paced:
        tau = lim.speed_tau_climb_s if s.climb_mps > 0.3 else lim.speed_tau_s
        if tau > dt_s:
            dv *= dt_s / tau
        if dv > lim.speed_up_mps2 * dt_s:
            dv = lim.speed_up_mps2 * dt_s
    s.eas_mps += step if dv > step else (-step if dv < -step else dv)
    s.tas_mps = s.eas_mps * eas2tas

    # climb: vertical-acceleration-limited approach to the (limited) demand
    if climb_cmd_mps > lim.climb_max_mps:
        climb_cmd_mps = lim.climb_max_mps
    elif climb_cmd_mps < -lim.sink_max_mps:
        climb_cmd_mps = -lim.sink_max_mps
    dc = climb_cmd_mps - s.climb_mps
    step = lim.vert_accel_mps2 * dt_s
    s.climb_mps += step if dc > step else (-step if dc < -step else dc)

    if not s.airborne:
        s.climb_mps = 0.0
        if s.tas_mps > 0.0:                      # ground roll: straight, no wind drift
            s.vel_east_mps = s.tas_mps * math.cos(s.psi_rad)
            s.vel_north_mps = s.tas_mps * math.sin(s.psi_rad)
            s.east_m += s.vel_east_mps * dt_s
            s.north_m += s.vel_north_mps * dt_s
        else:
            s.vel_east_mps = s.vel_north_mps = 0.0
        s.bank_rad = 0.0
        return

    # turn: psi_dot = -k g tan(bank) / V_tas  (positive bank = right = clockwise)
    v = s.tas_mps if s.tas_mps > 1.0 else 1.0
    d_psi = -lim.turn_efficiency * G_MPS2 * math.tan(s.bank_rad) / v * dt_s
    psi_mid = s.psi_rad + 0.5 * d_psi         # midpoint heading: second-order accurate arcs
    s.psi_rad += d_psi
    if s.psi_rad > math.pi:
        s.psi_rad -= 2.0 * math.pi
    elif s.psi_rad < -math.pi:
        s.psi_rad += 2.0 * math.pi

    # ground velocity = air velocity + wind
    s.east_m += (s.tas_mps * math.cos(psi_mid) + wind_east_mps) * dt_s
    s.north_m += (s.tas_mps * math.sin(psi_mid) + wind_north_mps) * dt_s
    s.vel_east_mps = s.tas_mps * math.cos(s.psi_rad) + wind_east_mps
    s.vel_north_mps = s.tas_mps * math.sin(s.psi_rad) + wind_north_mps
    s.up_m += s.climb_mps * dt_s
