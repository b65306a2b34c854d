"""The bundled default as its crew flies it, one aircraft two minutes late: it takes off when the
runway is free, holds on its own layer, is released by position onto its slot whole laps later,
and the fleet, once joined, covers the convoy with every pair separated (the dry run, fake fleet)."""

from pathlib import Path

import pytest

from convoy_mav.dryrun.run import DryRunOptions, run_dryrun

DEFAULT = Path(__file__).resolve().parents[2] / "missions" / "default.toml"


@pytest.mark.timeout(420)
def test_default_with_uav3_two_minutes_late(tmp_path):
    rep = run_dryrun(DEFAULT, tmp_path / "out", DryRunOptions(late_s={"uav3": 120.0}, timing="release",
                                                                land=False), log=lambda *a, **k: None)
    assert rep["passed"], rep.get("failures")
    cov = rep["coverage"]
    assert cov["covered_fraction"] >= 0.999 and cov["longest_gap_s"] <= 1.0, cov
    sep = rep["separation"]
    assert sep["separated"], sep["closest"]
    # its slot: entered within the handoff slack of the fleet, like the aircraft launched on time
    slack = rep["timing"]["handoff_slack_s"]
    a3 = next(a for a in rep["aircraft"] if a["aircraft"] == "uav3")
    assert abs(a3["relative_slot_error_s"]) <= slack, a3
