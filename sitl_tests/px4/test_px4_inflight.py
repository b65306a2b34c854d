"""In-flight circle correction on PX4's own SITL (opt-in, marker `px4`; see conftest.py for how to
run it; about 4 minutes: SIH runs at real time).

One fresh SIH fixed-wing (sysid 1) flies the small one-aircraft plan of record_inflight.py (a
52.3 m circle about 300 m north of the launch point) with its protection loiter commanded 20 %
wide (63 m; the .waypoints edited, plan.json still says which circle to fly). `dryrun --connect`
(scheduled start, in-flight correction on) must measure the wide circle, rewrite the loiter on
the vehicle (upload + read-back verify) so that PX4 flies the new radius at once and stays on the
loiter item, and the flown radius, fitted independently to the telemetry's third lap after
joining, must be the plan's within the correction tolerance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from px4_sitl import GCS_URL
from record_inflight import small_plan_dir

from convoy_mav.control.circle import fit_circle
from convoy_mav.control.correct import Tolerance
from convoy_mav.dryrun.run import DryRunOptions, run_dryrun
from convoy_mav.formats.tlog import read_tlog
from convoy_mav.lab.events import read_events
from convoy_mav.link.connection import Link

pytestmark = [pytest.mark.px4, pytest.mark.timeout(600)]


def test_circle_commanded_20_percent_wide_is_rewritten_and_flown_back_within_three_laps(px4_one, tmp_path):
    doc, seq, items = small_plan_dir(tmp_path / "plan")
    ac = doc["aircraft"][0]
    wrong = abs(items[seq].param3)
    assert wrong == round(1.2 * ac["commanded_radius_m"])
    with Link(GCS_URL) as link:
        px4_one.quiet_streams(link)
    rep = run_dryrun(tmp_path / "plan", tmp_path / "out",
                     DryRunOptions(connect=(GCS_URL,), laps=5.0), log=lambda *a, **k: None)
    tlog = tmp_path / "out" / "telemetry.tlog"
    tr = read_tlog(tlog)[1]
    ev = read_events(tlog)[1]
    join = ev.seq_start_s(seq)
    assert join is not None, ev.current
    e, n = tr.enu_m(ac["center_lat_deg"], ac["center_lon_deg"])
    t = tr.time_s
    corr = rep["aircraft"][0]["in_flight"]["corrections"]
    epoch = rep["time_base"]["tlog_epoch_s"]

    def lap_s(radius_m: float) -> float:            # the lap flown (SIH flies about 13.7 m/s)
        k = t >= join
        speed = np.hypot(np.diff(e[k]), np.diff(n[k])).sum() / (t[k][-1] - t[k][0])
        return 2.0 * math.pi * radius_m / speed

    def flown(t_from: float, t_to: float) -> float:
        k = (t >= t_from) & (t <= t_to)
        return fit_circle(e[k], n[k]).radius_m

    lap = lap_s(ac["radius_m"])
    # laps counted from the loiter item becoming current, the first from after the turn onto it
    laps = [flown(join + max(k, 0.1) * lap, join + (k + 1) * lap) for k in range(5)
            if join + (k + 1) * lap <= t[-1]]
    first, third = laps[0], laps[2]
    print(f"\nPX4 SITL: commanded {wrong:g} m for {ac['radius_m']:.1f} m planned; flown per lap "
          f"{', '.join(f'{r:.1f}' for r in laps)} m (lap {lap:.1f} s); corrections "
          f"{[(c['t_s'], c['old_radius_m'], c['new_radius_m'], c['ok']) for c in corr]}; "
          f"joined at T0+{join - epoch:.1f} s; MISSION_CURRENT {[(round(ts - epoch, 1), s) for ts, s in ev.current]}")
    assert first - ac["radius_m"] > 0.15 * ac["radius_m"], first          # it did fly wide
    assert corr and corr[0]["old_radius_m"] == wrong and all(c["ok"] for c in corr), corr
    assert abs(corr[-1]["new_radius_m"] - ac["commanded_radius_m"]) <= 2.0, corr   # PX4 flies what it is given
    assert corr[0]["t_s"] + epoch <= join + 2.0 * lap, (corr, join - epoch)          # measured within a lap or so
    assert abs(third - ac["radius_m"]) <= Tolerance().radius_m, (laps, corr)
    # the rewrite changed the loiter in place: PX4 never left the loiter item for another one
    # (an upload marking the take-off current sends it back over the staging legs)
    assert [s for (ts, s) in ev.current if ts >= join] == [seq], ev.current
