"""Deciding an in-flight correction of a loiter circle (pure, no sockets).

When the circle measured in flight (`circle.FlownCircle`) differs from the plan's circle (plan.json
aircraft[i].radius_m and centre) by more than a stated tolerance (`Tolerance`: radius 3 m, centre
5 m by default), the loiter item is rewritten:

- radius: commanded radius for the flown radius wanted, from the flown/commanded relation
  measured on this aircraft. With one measurement: ArduPlane flies R x EAS2TAS^2 plus an L1
  offset, so the gain is EAS2TAS^2 at the loiter's altitude (`arduplane_gain`) and the offset
  is what was measured; PX4 (no such scaling known here): proportional. With two commanded
  radii measured, the line through the last two.
  Rounded as the autopilot stores it (`stored_radius_m`): ArduPlane NAV_LOITER_UNLIM /
  LOITER_TO_ALT whole metres, LOITER_TURNS whole metres up to 255 m and 10 m steps above (8-bit
  storage, AP_Mission), PX4 a float. Never below the plan's `min_turn_radius_m` floor.
- centre: shifted by minus the flown centre's offset when that exceeds the tolerance.
A correction that the storage rounds back to the same item is not made (nothing can do better).

How the rewritten item is uploaded and made to take effect differs (`rewrite_upload`):
- ArduPlane keeps flying its in-memory copy of the current item after any upload
  (AP_Mission::replace_cmd) until it is restarted with MAV_CMD_DO_SET_MISSION_CURRENT.
- PX4 re-reads the current item as soon as an upload that changed the mission completes
  (navigator MissionBase::updateMavlinkMission -> onMissionUpdate -> set_mission_items), and
  takes the item the upload marks `current` as its current item (mavlink_mission.cpp
  handle_mission_item: `if (wp.current) _transfer_current_seq = wp.seq`; none marked: the same
  index). The plan files mark item 0, the take-off, current: uploaded as they are, PX4 in the
  air skips the take-off (Mission::setActiveMissionItems) and flies the mission again from the
  staging legs. So PX4 gets the loiter itself marked current (nothing else), and needs no
  restart; it has none either: no module handles MAV_CMD_DO_SET_MISSION_CURRENT, Commander
  answers UNSUPPORTED. Flown on PX4 SITL 02e73e3b: sitl_tests/data/px4/inflight.json (probes)
  and sitl_tests/px4/test_px4_inflight.py (the correction).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from convoy_mav.control.circle import FlownCircle
from convoy_mav.geo import enu2geodetic
from convoy_mav.missions.build import eas2tas_isa
from convoy_mav.missions.items import MissionItem

NAV_LOITER_UNLIM = 17
NAV_LOITER_TURNS = 18
NAV_LOITER_TIME = 19
NAV_LOITER_TO_ALT = 31
LOITERS = (NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME, NAV_LOITER_TO_ALT)


@dataclass(frozen=True)
class Tolerance:
    """How far the flown circle may be from the plan's before it is corrected (metres)."""

    radius_m: float = 3.0
    center_m: float = 5.0
    # a measurement counts only for a steady circle: rms residual at most max_rms_m metres or
    # max_rms_frac of the radius, whichever is more (in wind a loiter is not a perfect circle),
    # over at least min_arc_rad (three quarters of a lap: a 20 % wrong circle is measured,
    # corrected, re-measured and corrected again within three laps of joining)
    max_rms_m: float = 3.0
    max_rms_frac: float = 0.05
    min_arc_rad: float = 0.75 * 2.0 * math.pi
    max_drift_m: float = 2.5      # newer and older half of the window agree on the radius (m)

    def rms_limit_m(self, radius_m: float) -> float:
        return max(self.max_rms_m, self.max_rms_frac * radius_m)


def radius_param(it: MissionItem, autopilot: str) -> int | None:
    """Index (1-4) of the item's radius parameter, or None when it has no radius to rewrite
    (ArduPlane LOITER_TIME flies WP_LOITER_RAD: its param3 is not a radius)."""
    if it.command in (NAV_LOITER_UNLIM, NAV_LOITER_TURNS):
        return 3
    if it.command == NAV_LOITER_TO_ALT:
        return 2
    if it.command == NAV_LOITER_TIME and autopilot == "px4":
        return 3
    return None


def commanded_radius_of(it: MissionItem, autopilot: str) -> float | None:
    """The item's commanded radius, metres (unsigned; the sign is the direction)."""
    k = radius_param(it, autopilot)
    return abs(getattr(it, f"param{k}")) if k else None


def stored_radius_m(radius_m: float, command: int, autopilot: str) -> float:
    """A radius as the autopilot will store it, metres (to nearest)."""
    if autopilot == "px4":
        return round(radius_m, 2)
    if command == NAV_LOITER_TURNS and radius_m > 255.0:
        return float(min(2550, 10 * round(radius_m / 10.0)))
    return float(max(1, round(radius_m)))


@dataclass(frozen=True)
class Correction:
    """A rewrite of the loiter item: new radius and/or centre (None: unchanged)."""

    old_radius_m: float
    new_radius_m: float
    center_shift_east_m: float = 0.0
    center_shift_north_m: float = 0.0
    reason: str = ""

    @property
    def shifts_center(self) -> bool:
        return bool(self.center_shift_east_m or self.center_shift_north_m)


@dataclass
class RadiusRelation:
    """(commanded, flown) radius pairs measured on one aircraft, metres."""

    pairs: list[tuple[float, float]] = field(default_factory=list)

    def add(self, commanded_m: float, flown_m: float) -> None:
        self.pairs = [p for p in self.pairs if p[0] != commanded_m] + [(commanded_m, flown_m)]

    def commanded_for(self, flown_m: float, gain: float | None = None) -> float:
        """Commanded radius expected to fly `flown_m` (needs at least one pair). With one pair:
        flown = gain x commanded + offset, the offset measured (ArduPlane: gain EAS2TAS^2, the
        offset L1's), or flown proportional to commanded when no gain is known."""
        (c1, f1) = self.pairs[-1]
        if len(self.pairs) >= 2:
            c0, f0 = self.pairs[-2]
            slope = (f1 - f0) / (c1 - c0)
            if 0.5 <= slope <= 2.0:           # a plausible local gain; else one pair below
                return c1 + (flown_m - f1) / slope
        if gain:
            return c1 + (flown_m - f1) / gain
        return c1 * flown_m / f1


def arduplane_gain(alt_amsl_m: float) -> float:
    """d(flown)/d(commanded) of an ArduPlane loiter: EAS2TAS^2 at the loiter's altitude above sea
    level (AP_L1_Control::loiter_radius with NAVL1_LIM_BANK 0; standard atmosphere)."""
    return eas2tas_isa(alt_amsl_m) ** 2


def decide(fit: FlownCircle, *, planned_radius_m: float, item: MissionItem, autopilot: str,
           relation: RadiusRelation, tol: Tolerance = Tolerance(),
           min_radius_m: float | None = None, gain: float | None = None) -> Correction | None:
    """The correction to make after measuring `fit` while `item` was flown, or None.

    `fit` is about the planned centre (its centre offset is the flown centre's error). The
    measurement is added to `relation` (a steady one only: a circle still converging says
    nothing about the commanded radius)."""
    if not fit.steady(tol.rms_limit_m(fit.radius_m), tol.min_arc_rad, tol.max_drift_m):
        return None
    old = commanded_radius_of(item, autopilot)
    if old is None or old <= 0:
        return None
    relation.add(old, fit.radius_m)
    err = fit.radius_m - planned_radius_m
    new = old
    why = []
    if abs(err) > tol.radius_m:
        want = relation.commanded_for(planned_radius_m, gain)
        want = min(2.0 * old, max(0.5 * old, want))        # one step never more than halves/doubles
        if min_radius_m:
            want = max(want, min_radius_m)
        new = stored_radius_m(want, item.command, autopilot)
        if new != old:
            why.append(f"flown radius {fit.radius_m:.1f} m for {planned_radius_m:.1f} m planned")
    de = dn = 0.0
    if fit.center_offset_m > tol.center_m:
        de, dn = -fit.center_east_m, -fit.center_north_m
        why.append(f"flown centre {fit.center_offset_m:.1f} m off")
    if not why:
        return None
    return Correction(old, new, de, dn, "; ".join(why))


def corrected_item(item: MissionItem, c: Correction, autopilot: str, alt_ref_m: float = 0.0, *,
                   earth: str = "wgs84") -> MissionItem:
    """The loiter item rewritten for `c` (radius sign, i.e. direction, kept)."""
    k = radius_param(item, autopilot)
    out = item
    if k is not None and c.new_radius_m != c.old_radius_m:
        old = getattr(item, f"param{k}")
        out = replace(out, **{f"param{k}": math.copysign(c.new_radius_m, old if old else 1.0)})
    if c.shifts_center:
        lat, lon, _ = enu2geodetic(c.center_shift_east_m, c.center_shift_north_m, 0.0,
                                   item.lat_deg, item.lon_deg, alt_ref_m, earth=earth)
        out = replace(out, x=int(round(lat * 1e7)), y=int(round(lon * 1e7)))
    return out


def rewrite_upload(items: list[MissionItem], seq: int, autopilot: str) -> tuple[list[MissionItem], bool]:
    """The mission to upload to rewrite loiter `seq` in flight, and whether the item must then be
    restarted (MAV_CMD_DO_SET_MISSION_CURRENT) to take effect (module docstring): ArduPlane the
    mission as it is, restarted; PX4 with only `seq` marked current, not restarted."""
    if autopilot == "px4":
        return [replace(it, current=1 if i == seq else 0) for i, it in enumerate(items)], False
    return list(items), True
