"""The lab's pure parts and guards: SITL command lines, the namespace guard, the fidelity matrix,
fixture trimming and flight events (on the recorded SITL flights), the benchmark's table."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
from pymavlink import mavutil

from convoy_mav.lab import fidelity
from convoy_mav.lab.arduplane import (ArduPlaneFleet, SitlBinary, SitlError, SitlInstance, param_file_text,
                                      sitl_command)
from convoy_mav.lab.events import read_events
from convoy_mav.lab.netns import in_private_netns, interfaces
from convoy_mav.lab.record import trim_tlog
from convoy_mav.lab.scenarios import MATRIX, N_AIRCRAFT, cell_toml, slack_of

DATA = Path(__file__).resolve().parents[1] / "data" / "arduplane"


def test_sitl_command_line_listens_on_its_instance_port_without_waiting():
    b = SitlBinary(Path("/opt/ap/arduplane"), Path("/opt/ap/plane.parm"))
    inst = SitlInstance(2, 3, (-35.363262, 149.165237, 584.0, 90.0), speedup=10.0)
    cmd = sitl_command(b, inst, Path("/tmp/x/extra.parm"))
    assert cmd[0] == "/opt/ap/arduplane"
    assert cmd[cmd.index("--defaults") + 1] == "/opt/ap/plane.parm,/tmp/x/extra.parm"
    assert "-I2" in cmd and cmd[cmd.index("--sysid") + 1] == "3"
    assert cmd[cmd.index("--home") + 1] == "-35.3632620,149.1652370,584.00,90.0"
    assert cmd[cmd.index("--serial0") + 1] == "tcp:0"         # no ":wait": boots without a client
    assert inst.port == 5780 and inst.endpoint == "tcp:127.0.0.1:5780"
    assert param_file_text({"SIM_WIND_SPD": 6.0, "SIM_WIND_DIR": 270.0}) == "SIM_WIND_DIR 270\nSIM_WIND_SPD 6\n"


def test_sitl_is_never_started_outside_a_private_network_namespace(tmp_path):
    if in_private_netns():
        pytest.skip("this test process already runs in a private network namespace")
    assert "lo" in interfaces() and len(interfaces()) > 1
    fleet = ArduPlaneFleet(1, home=(0.0, 0.0, 0.0, 0.0), binary=SitlBinary(Path("/bin/true"), Path("/dev/null")),
                           keep_dir=tmp_path / "sitl")
    with pytest.raises(SitlError, match="private network namespace"):
        fleet.start()
    assert not (tmp_path / "sitl").exists()              # nothing was started or written


def test_fidelity_matrix_cells_have_the_slack_they_are_named_for_and_no_spare_aircraft():
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import parse_scenario

    assert len(MATRIX) == 12 and len({c.name for c in MATRIX}) == 12
    for cell in MATRIX:
        plan = make_plan(parse_scenario(tomllib.loads(cell_toml(cell))))
        assert plan.n_aircraft == plan.n_required == N_AIRCRAFT, cell.name
        assert slack_of(plan) == pytest.approx(cell.slack, abs=0.005), cell.name
        assert plan.launch_alt_amsl_m == cell.field_m


def test_trimmed_fixture_keeps_exactly_the_asked_types(tmp_path):
    src = DATA / "single-field0" / "telemetry.tlog"
    dst = tmp_path / "gpi.tlog"
    n = trim_tlog(src, dst, types={"GLOBAL_POSITION_INT"})
    m = mavutil.mavlink_connection(str(dst), notimestamps=False)
    kinds, count = set(), 0
    while (msg := m.recv_match()) is not None:
        kinds.add(msg.get_type())
        count += 1
    m.close()
    src_count = 0
    m = mavutil.mavlink_connection(str(src), notimestamps=False)
    while m.recv_match(type="GLOBAL_POSITION_INT") is not None:
        src_count += 1
    m.close()
    assert kinds == {"GLOBAL_POSITION_INT"} and count == n == src_count > 1000


def test_flight_events_of_a_recorded_common_start():
    ev = read_events(DATA / "default-common" / "telemetry.tlog")
    assert sorted(ev) == [1, 2, 3, 4, 5, 6]
    for e in ev.values():
        t_auto = e.mode_at(10)
        assert e.armed_s is not None and t_auto is not None and e.armed_s <= t_auto   # armed, then AUTO
        assert [s for _t, s in e.current if _t >= t_auto][:1] == [1]                   # from item 1
        assert e.seq_start_s(6) > e.seq_start_s(4) > t_auto


def test_fidelity_table_from_saved_figures(tmp_path, capsys):
    rep = json.loads((DATA / "default-common" / "report.json").read_text())
    row = fidelity.summarise(rep)
    assert row["covered"] == rep["coverage"]["covered_fraction"] and row["passed"] == rep["passed"]
    assert row["flown_radius_m"] == pytest.approx(129.9, abs=0.2)
    doc = {"date": "2026-12-16", "ardupilot_commit": "abc", "cells": {},
           "results": {"default": {"real common": row}, "other": {"fake common": row}}}
    f = tmp_path / "fig.json"
    f.write_text(json.dumps(doc))
    assert fidelity.main(["--table-from", str(f)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].endswith("2026-12-16, ArduPilot abc")
    # one column per run any cell has; a cell without it says so
    assert "real common" in out[1] and "fake common" in out[1] and "real scheduled" not in out[1]
    assert out[3].startswith("| default | 113.9 | 100.00, 0.0, 129.9,") and out[3].endswith("| not run |")
    assert out[4].startswith("| other | 113.9 | not run | 100.00, 0.0, 129.9,")
