"""Relief in flight on the connected fleet (issue 18): `start`'s part of control.relief.

The plan's reliefs (plan.json aircraft with `relieves`, missions.relief_sorties) are started at
their launch times and released from their holds by position like any aircraft; this follows
each slot's chain of sorties, says which aircraft holds each slot now (`holders`: phase keeping
spaces those), judges each relief on its slot (control.relief.ReliefJudge) and then sends the
relieved one home at its leave point, the way `convoy-mav land` does (control.land), with its
planned airspeed back; and it sees each relieved one land and disarm.
"""

from __future__ import annotations

import math
from dataclasses import replace

from convoy_mav.control.land import send_home, landing_targets, leave_due
from convoy_mav.control.relief import ReliefJudge, Swap
from convoy_mav.errors import ConvoyMavError
from convoy_mav.geo import geodetic2enu
from convoy_mav.link.start import change_speed

# a relief is on its slot within this share of the handoff slack (and at least 0.5 s, at most 2 s):
# the convoy stays watched while it is that close to the slot's point
SLOT_SHARE = 0.5


class Reliefs:
    def __init__(self, ses, mapping: dict[str, int]):
        self.ses = ses
        plan = ses.pm.plan
        acs = plan.get("aircraft") or []
        self.relieves = {a["name"]: a["relieves"] for a in acs if a.get("relieves")}
        self.next_of = {v: k for k, v in self.relieves.items()}
        self.slot = {a["name"]: a.get("slot") or a["name"] for a in acs}
        self.firsts = [a["name"] for a in acs if not a.get("relieves")]
        for n in self.relieves:
            ses.st[n].relief = True
        slack = float(plan.get("handoff_slack_s") or 0.0)
        tol = min(2.0, max(0.5, SLOT_SHARE * slack)) if slack > 0 and math.isfinite(slack) else 0.5
        lap = ses.ft.lap_s
        sched = {r["name"]: r for r in plan.get("schedule") or []}
        self.swaps = {r: Swap(p, r, self.slot[r], sched.get(r, {}).get("first_entry_s")) for r, p in self.relieves.items()}
        self.judges = {r: ReliefJudge(sw, tolerance_s=tol, hold_s=lap) for r, sw in self.swaps.items()}
        self.due: set[str] = set()          # relieved ones to send home at their leave point
        self.sending: set[str] = set()
        self.targets = {t.name: t for t in landing_targets(ses.pm, mapping)} if self.relieves else {}
        self.on_circle: set[str] = set()     # reliefs seen settled on their circle
        # relieved ones go home one at a time, the crew's interval apart (as `land` sends them): sent
        # as their reliefs were judged, three came down on the runway 3 m apart (random cell rnd1222-03)
        from convoy_mav.control.land import crew_interval_s
        self.interval_s = crew_interval_s(plan)
        self.last_sent_s = -math.inf            # vehicle s after T0 of the last one sent home
        self.whole_again = False             # a spare now holds a lost one's slot: re-space for it

    def __bool__(self) -> bool:
        return bool(self.relieves)

    def retired(self) -> set[str]:
        return {n for n, s in self.ses.st.items() if s.retired_s is not None}

    def holders(self, missing: set[str]) -> list[str]:
        """The aircraft holding each slot now: the first of the slot's chain of sorties, then each
        relief once the one before it has gone home, or was lost or refused and the relief flies."""
        st, out = self.ses.st, []
        for first in self.firsts:
            h = first
            while h in self.next_of:
                r = self.next_of[h]
                if st[r].started and not st[r].error and (
                        st[h].retired_s is not None
                        # one lost: its relief, launched early as its spare (spare_for), holds the
                        # slot once it flies it (on its circle), not while it is still on its way
                        or ((h in missing or st[h].error) and r in self.on_circle)):
                    h = r
                else:
                    break
            out.append(h)
        return out

    def spare_for(self, lost: str) -> str | None:
        """The relief of a lost aircraft's slot, if it has not taken off yet: launched now, it is
        the slot's spare (released by position into the slot like any relief)."""
        r = self.next_of.get(lost)
        return r if r is not None and not self.ses.st[r].started and not self.ses.st[r].error else None

    def launch_spare(self, lost: str, to_start: dict[str, float], holds: dict, crew: bool, out, tty: bool) -> None:
        """A lost aircraft's spare (spare_for) launched now instead of at its time -- by start
        (`to_start`), or by the crew, told so -- and released from its hold (`holds`) on the first
        beat it can make: its planned release whole laps earlier, the same slot."""
        spare = self.spare_for(lost)
        if spare is None or not (spare in to_start or crew):
            return
        now_s = self.ses.since_t0(spare)
        was = to_start.get(spare, self.ses.by_name[spare].start_s)
        if spare in to_start:
            to_start[spare] = min(was, now_s)
        hr = holds.get(spare)
        if hr is not None and was > now_s:
            laps = math.floor((was - now_s) / hr.h.lap_s)
            hr.h = replace(hr.h, release_s=hr.h.release_s - laps * hr.h.lap_s)
        _say(out, tty, (f"launch {spare} now" if crew else f"{spare} launches now")
             + f" as the spare of {lost}'s slot (its relief), not at +{was:.0f} s")

    def open_swaps(self, missing: set[str]) -> list[str]:
        """Reliefs flying whose relieved one has not been sent home yet (and still can be)."""
        st = self.ses.st
        return [r for r, sw in self.swaps.items() if sw.leave_s is None and st[r].started and not st[r].error
                and st[sw.relieved].started and not st[sw.relieved].error and sw.relieved not in missing]

    def last_leave_s(self) -> float:
        """When the last relieved one was sent home (s after T0; -inf: none yet)."""
        return max((sw.leave_s for sw in self.swaps.values() if sw.leave_s is not None), default=-float("inf"))

    def step(self, now: dict[str, float], ref: float | None, missing: set[str], out, tty: bool) -> None:
        """One look: judge the reliefs flying, send home the relieved ones due, see them land."""
        ses, st = self.ses, self.ses.st
        for r in self.relieves:
            if r in now and r not in self.on_circle and st[r].ahead_s is not None and ses.fleet_ref.settled(r, now[r]):
                self.on_circle.add(r)
                p = self.relieves[r]
                if p in missing or st[p].error:
                    self.whole_again = True
                    self.swaps[r].on_slot_s = now[r]
                    _say(out, tty, f"{r} flies {self.slot[r]}'s slot in place of {p} (lost) from +{now[r]:.0f} s")
        for r, judge in self.judges.items():
            p, sw = self.relieves[r], self.swaps[r]
            if sw.leave_s is not None or p in self.due or r not in now or st[r].error:
                continue
            if st[p].retired_s is not None or st[p].error or p in missing or not st[p].started:
                continue            # nothing to relieve: the holders rule gives the relief the slot
            # against the slot the relieved one keeps, as re-spaced (shift_of), like phase keeping --
            # or against where the relieved one flies it now: flying there, the relief changes
            # nothing of the coverage when the other leaves (a windy random cell, rnd1225-02: each
            # relief flew with its relieved one, both 2 s off the fleet, and never "on the slot")
            err = None if st[r].ahead_s is None else st[r].ahead_s + ses.shift_of(p) - (ref or 0.0)
            if err is not None and st[p].ahead_s is not None and abs(st[r].ahead_s - st[p].ahead_s) < abs(err):
                err = st[r].ahead_s - st[p].ahead_s
            if judge.update(now[r], err, ses.fleet_ref.settled(r, now[r])):
                self.due.add(p)
                _say(out, tty, f"{r} on {sw.slot}'s slot ({err:+.1f} s) for a lap since +{sw.on_slot_s:.0f} s: "
                               f"{p} leaves for home at its leave point")
        for p in sorted(self.due - self.sending):
            if p in now and now[p] < self.last_sent_s + self.interval_s:
                continue                     # the one before it left less than an interval ago
            if self._at_leave_point(p):
                self.sending.add(p)
                self.last_sent_s = max(self.last_sent_s, now.get(p, self.last_sent_s))
                self._send(p, now)
        for r, sw in self.swaps.items():
            p = sw.relieved
            if st[p].retired_s is not None and not st[p].landed and self._landed(p):
                st[p].landed = True
                sw.landed_s = ses.since_t0(p)
                _say(out, tty, f"{p}: landed and disarmed at +{sw.landed_s:.0f} s")

    def _at_leave_point(self, p: str) -> bool:
        ses, t = self.ses, self.targets.get(p)
        if t is None:
            return True
        pos = ses.links[p].latest(t.sysid, "GLOBAL_POSITION_INT", max_age_s=2.0)
        if pos is None:
            return False
        e, n, _ = geodetic2enu(pos.lat / 1e7, pos.lon / 1e7, 0.0, t.center_lat_deg, t.center_lon_deg, 0.0,
                               earth=ses.by_name[p].earth)
        return leave_due(math.atan2(n, e), t.leave_rad, t.direction)

    def _send(self, p: str, now: dict[str, float]) -> None:
        ses = self.ses
        r = self.next_of[p]
        sw, a = self.swaps[r], ses.by_name[p]
        t = self.targets.get(p)

        def go():
            try:
                sw.command = send_home(ses.clients[p], ses.links[p], t) if t is not None else ""
            except ConvoyMavError as exc:
                sw.error = f"not sent home: {exc}"
                self.sending.discard(p)      # the next look at its leave point tries again
                return
            sw.leave_s = ses.since_t0(p)
            self.last_sent_s = max(self.last_sent_s, sw.leave_s)
            ses.st[p].retired_s = sw.leave_s
            ses.st[p].ahead_s = None
            # the relief keeps the very slot the relieved one held (re-spaced or re-slotted)
            held = getattr(ses, "slot_of", {})
            ses.slot_of = {**held, r: held.get(p, p)}
            try:
                change_speed(ses.clients[p], a.airspeed_mps)     # home at the planned airspeed
            except ConvoyMavError:
                pass
        ses.spawn(p, go, None)

    def _landed(self, p: str) -> bool:
        ses, a = self.ses, self.ses.by_name[p]
        info = ses.links[p].vehicles().get(a.sysid)
        pos = ses.links[p].latest(a.sysid, "GLOBAL_POSITION_INT")
        return info is not None and not info.armed and pos is not None and pos.relative_alt < 5000


def _say(out, tty: bool, line: str) -> None:
    print(("\r\033[K" if tty else "") + line, file=out, flush=True)
