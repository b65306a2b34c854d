"""The circle an autopilot really flies for a commanded loiter radius, and the inverse.

Pure maths (no I/O). Lengths in metres, speeds in m/s, angles in degrees.

ArduPlane (AP_L1_Control, ArduPilot 90700977, read in source and confirmed on its SITL):
- `loiter_radius(R)` aims at R * EAS2TAS^2 when NAVL1_LIM_BANK is 0 (the default); otherwise,
  with the sea-level radius Rsl = V_target^2 / (g tan LIM_BANK): R * EAS2TAS^2 if Rsl > R, else
  max(Rsl * EAS2TAS^2, R). EAS2TAS is the autopilot's own estimate at the aircraft's altitude
  above sea level (the barometer plus the field elevation of the EKF origin).
- `update_loiter` then flies a PD law on the radial error (Kx = (2 pi / NAVL1_PERIOD)^2) plus the
  centripetal term V^2 / r; an airframe that turns with only a fraction k of the demanded lateral
  acceleration settles where k (Kx e + V^2 / r) = V^2 / r, e = r - aim, i.e.
  r = (aim + sqrt(aim^2 + 4 c)) / 2 with c = V^2 (1/k - 1) / Kx: a few metres wide. k = 0.75
  at 23.5 m/s reproduces the real ArduPlane logs (shared/data/arduplane: 158.1 / 206.9 m flown
  for aims of 151.5 / 201.9 m), and k falling with the airspeed (`turn_efficiency_at`) ArduPilot
  SITL at every field (NAVL1_PERIOD 15, 129 m commanded: 137.8 m flown at sea level, this model
  137.7 m; 157.9 m at 1,500 m: 157.8 m; 173.6 m at 2,500 m: 173.5 m). With k constant the
  model flew 2 m wide at 2,500 m, where SITL's pitot artifact has it fly 28.5 m/s.
- NAV_LOITER_UNLIM stores the radius in whole metres; LOITER_TURNS in whole metres up to 255 m
  and in 10 m steps above (AP_Mission::mission_cmd_to_mavlink_int / format_loiter).
- DO_CHANGE_SPEED does not change the aim when NAVL1_LIM_BANK is 0.

PX4 (FixedwingPositionControl with NPFG, main 02e73e3b): the loiter item's radius is tracked as
the ground circle; its SITL flew 150.19 / 150.32 m for 150 m. The model is the identity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from convoy_mav.planner.l1 import aim_for_settled_m, settled_circle, settled_radius_m
from convoy_mav.planner.physics import G_MPS2

# ArduPlane firmware defaults (AP_L1_Control var_info)
NAVL1_PERIOD_DEFAULT_S = 17.0
NAVL1_LIM_BANK_DEFAULT_DEG = 0.0
NAVL1_DAMPING_DEFAULT = 0.75
ROLL_LIMIT_DEG_DEFAULT = 45.0          # ROLL_LIMIT_DEG
ROLL_TAU_S_DEFAULT = 0.5               # RLL2SRV_TCONST
# Fraction of the demanded lateral acceleration the airframe turns with (fitted, see above), at
# the real logs' 23.5 m/s. It is not a constant: ArduPilot SITL's settling offset e r = c grows
# only as the square root of the true airspeed, not as V^2 (c = 1,028 m^2 at 22.2 m/s, 1,077 at
# 24.5, 1,120 at 25.7, 1,155 at 28.5: fixtures single-field0/1500/2500 and the lab matrix; the
# real logs at 23.5 m/s: 1,039), so 1/k - 1 scales as V^-1.5 (`turn_efficiency_at`).
L1_TURN_EFFICIENCY = 0.75
TURN_EFFICIENCY_REF_MPS = 23.5
TURN_EFFICIENCY_SPEED_EXP = 1.5


def turn_efficiency_at(tas_mps: float, k_ref: float = L1_TURN_EFFICIENCY,
                       v_ref_mps: float = TURN_EFFICIENCY_REF_MPS) -> float:
    """The airframe's turn efficiency at a true airspeed: 1/k - 1 = (1/k_ref - 1) (v_ref / V)^1.5;
    k_ref itself with v_ref_mps 0."""
    if v_ref_mps <= 0.0:
        return k_ref
    return 1.0 / (1.0 + (1.0 / k_ref - 1.0) * (v_ref_mps / max(tas_mps, 1.0)) ** TURN_EFFICIENCY_SPEED_EXP)


def eas2tas_isa(alt_amsl_m: float) -> float:
    """True / equivalent airspeed in the ISA troposphere: sqrt(rho0 / rho), with
    rho/rho0 = (T/T0)^(g/(L R) - 1), T = T0 - L h, T0 = 288.15 K, L = 0.0065 K/m."""
    t = 288.15 - 0.0065 * max(0.0, min(alt_amsl_m, 11000.0))
    return math.sqrt((288.15 / t) ** 4.2558797)


def store_whole_m(radius_m: float) -> float:
    """NAV_LOITER_UNLIM on ArduPlane: whole metres (nearest)."""
    return float(max(1, round(radius_m)))


def store_loiter_turns_m(radius_m: float) -> float:
    """LOITER_TURNS on ArduPlane: whole metres up to 255 m, tens of metres above (nearest)."""
    if radius_m <= 255.4:
        return float(max(1, round(radius_m)))
    return float(10 * round(radius_m / 10.0))


def store_float_m(radius_m: float) -> float:
    """PX4 stores a float; rounded to 1 cm only so files carry it exactly."""
    return round(radius_m * 100.0) / 100.0


@dataclass(frozen=True)
class LoiterModel:
    """How one autopilot flies a loiter of a commanded radius at one altitude and speed.

    autopilot: "ardupilot" | "px4". eas2tas: the autopilot's EAS2TAS at the loiter altitude.
    tas_mps: the true airspeed flown there. target_eas_mps: the airspeed target (NAVL1_LIM_BANK).
    compensate: False plans the old way (command the planned radius; its flown circle is then
    only predicted, not corrected). wind_mps: the steady wind the loiter is flown in; with it,
    ArduPlane's circle is a little wider and its centre lies off the commanded one
    (`center_offset_m`, planner.l1.settled_circle): L1's settling offset grows with the
    groundspeed, which changes round the lap.
    """

    autopilot: str = "ardupilot"
    eas2tas: float = 1.0
    tas_mps: float = 22.0
    target_eas_mps: float = 22.0
    lim_bank_deg: float = NAVL1_LIM_BANK_DEFAULT_DEG
    l1_period_s: float = NAVL1_PERIOD_DEFAULT_S
    turn_efficiency: float = L1_TURN_EFFICIENCY        # at turn_efficiency_ref_mps (0: at any speed)
    compensate: bool = True
    turn_efficiency_ref_mps: float = TURN_EFFICIENCY_REF_MPS
    wind_mps: float = 0.0
    l1_damping: float = NAVL1_DAMPING_DEFAULT
    roll_limit_deg: float = ROLL_LIMIT_DEG_DEFAULT
    roll_tau_s: float = ROLL_TAU_S_DEFAULT

    def at(self, *, eas2tas: float, tas_mps: float) -> LoiterModel:
        return replace(self, eas2tas=eas2tas, tas_mps=tas_mps)

    # --- ArduPlane pieces
    def _sea_level_radius_m(self) -> float | None:
        b = min(max(self.lim_bank_deg, 0.0), 89.0)
        if b <= 0.0 or self.target_eas_mps <= 0.0:
            return None
        return self.target_eas_mps ** 2 / (G_MPS2 * math.tan(math.radians(b)))

    def aim_m(self, commanded_m: float) -> float:
        """The radius the L1 controller aims at (AP_L1_Control::loiter_radius)."""
        if self.autopilot != "ardupilot":
            return commanded_m
        k2 = self.eas2tas ** 2
        rsl = self._sea_level_radius_m()
        if rsl is None or rsl > commanded_m:
            return commanded_m * k2
        return max(rsl * k2, commanded_m)

    @property
    def k(self) -> float:
        """The turn efficiency at this model's true airspeed."""
        return turn_efficiency_at(self.tas_mps, self.turn_efficiency, self.turn_efficiency_ref_mps)

    def settled_m(self, aim_m: float) -> float:
        """Where L1 settles for an aim (see the module docstring)."""
        if self.autopilot != "ardupilot":
            return aim_m
        return settled_radius_m(aim_m, self.tas_mps, period_s=self.l1_period_s, turn_efficiency=self.k)

    def _in_wind(self, aim_m: float, direction: int, wind_mps: float):
        return settled_circle(round(aim_m, 2), round(self.tas_mps, 3), round(wind_mps, 2), direction,
                              period_s=self.l1_period_s, damping=self.l1_damping,
                              turn_efficiency=round(self.k, 4), roll_tau_s=self.roll_tau_s,
                              roll_limit_deg=self.roll_limit_deg)

    def wind_widening_m(self, aim_m: float) -> float:
        """How much wider than in still air L1 settles in this wind (metres; ArduPlane)."""
        if self.autopilot != "ardupilot" or self.wind_mps <= 0.0:
            return 0.0
        return self._in_wind(aim_m, -1, self.wind_mps).radius_m - self._in_wind(aim_m, -1, 0.0).radius_m

    def flown_m(self, commanded_m: float) -> float:
        """The radius flown for a commanded one."""
        aim = self.aim_m(abs(commanded_m))
        return self.settled_m(aim) + self.wind_widening_m(aim)

    def center_offset_m(self, commanded_m: float, clockwise: bool) -> tuple[float, float]:
        """Where the flown circle's centre lies from the commanded one in this wind: (metres
        downwind, metres left of downwind).
        (0, 0) in still air and for PX4 (its loiter tracks the ground circle)."""
        if self.autopilot != "ardupilot" or self.wind_mps <= 0.0:
            return 0.0, 0.0
        c = self._in_wind(self.aim_m(abs(commanded_m)), 1 if clockwise else -1, self.wind_mps)
        return c.along_m, c.across_m

    def min_flown_m(self) -> float:
        """The smallest circle this autopilot flies whatever is commanded (NAVL1_LIM_BANK floor);
        0 when there is none."""
        rsl = self._sea_level_radius_m()
        if self.autopilot != "ardupilot" or rsl is None:
            return 0.0
        return self.settled_m(rsl * self.eas2tas ** 2)

    def command_for(self, flown_m: float, store=store_whole_m) -> float:
        """The stored radius whose flown circle is closest to flown_m (the nearest storable
        value around the exact inverse); with compensate=False the plan's radius as stored."""
        if not self.compensate or self.autopilot != "ardupilot":
            return store(flown_m)
        aim = aim_for_settled_m(flown_m, self.tas_mps, period_s=self.l1_period_s, turn_efficiency=self.k)
        aim -= self.wind_widening_m(aim)
        k2 = self.eas2tas ** 2
        rsl = self._sea_level_radius_m()
        # LIM_BANK set: a command >= Rsl is flown max(Rsl k^2, R), one below Rsl falls back to
        # R k^2, so every aim is reachable: the aim itself when it is above Rsl k^2
        exact = aim if (rsl is not None and aim >= rsl * k2) else aim / k2
        base = store(exact)
        step = 10.0 if base > 255 and store is store_loiter_turns_m else 1.0
        cands = [store(base + i * step) for i in (-1, 0, 1)]
        return min(cands, key=lambda c: (abs(self.flown_m(c) - flown_m), c))


def loiter_model(autopilot: str, *, alt_amsl_m: float, airspeed_eas_mps: float,
                 lim_bank_deg: float = NAVL1_LIM_BANK_DEFAULT_DEG,
                 l1_period_s: float = NAVL1_PERIOD_DEFAULT_S, tas_scale: float = 1.0,
                 sitl_pitot: bool = False, compensate: bool = True, wind_mps: float = 0.0,
                 roll_limit_deg: float = ROLL_LIMIT_DEG_DEFAULT,
                 roll_tau_s: float = ROLL_TAU_S_DEFAULT) -> LoiterModel:
    """The loiter model at a loiter altitude (metres above sea level) and commanded airspeed.

    True airspeed: EAS * EAS2TAS (ISA) * tas_scale (an airspeed calibration error: the ratio of
    the true airspeed flown to the one expected). sitl_pitot: ArduPilot SITL's simulated pitot,
    which divides by EAS2TAS twice (SIM_Aircraft::update_eas_airspeed and
    SITL_State::_update_airspeed), so its aircraft fly EAS * EAS2TAS^2.
    """
    k = eas2tas_isa(alt_amsl_m)
    tas = airspeed_eas_mps * (k * k if sitl_pitot else k) * tas_scale
    return LoiterModel(autopilot=autopilot, eas2tas=k, tas_mps=tas, target_eas_mps=airspeed_eas_mps,
                       lim_bank_deg=lim_bank_deg, l1_period_s=l1_period_s, compensate=compensate,
                       wind_mps=wind_mps, roll_limit_deg=roll_limit_deg, roll_tau_s=roll_tau_s)
