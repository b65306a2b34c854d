"""`convoy-mav plan` of a watch longer than a battery: the relief schedule in plan.json, in words
and as relief.png; a battery too short is refused in one line and nothing is written."""

import json
from pathlib import Path

from PIL import Image

from convoy_mav.cli import main

WATCH = Path(__file__).resolve().parents[2] / "missions" / "watch.toml"


def test_plan_writes_the_relief_schedule(tmp_path, capsys):
    assert main(["plan", str(WATCH), "--out", str(tmp_path / "p")]) == 0
    out = capsys.readouterr().out
    doc = json.loads((tmp_path / "p" / "plan.json").read_text())
    rel = doc["relief"]
    sorties = rel["sorties"]
    assert rel["slots"] == 6 and rel["reliefs"] >= 18            # each slot relieved at least 3 times in 2 h
    assert rel["airframes"] == len({s["airframe"] for s in sorties}) >= 12
    for s in sorties:
        assert s["land_s"] - s["launch_s"] <= 2400.0 + 0.1         # never beyond a battery
    for slot in {s["slot"] for s in sorties}:
        chain = sorted((s for s in sorties if s["slot"] == slot), key=lambda s: s["on_slot_s"])
        assert chain[0]["on_slot_s"] <= rel["watch_start_s"] and chain[-1]["leave_s"] >= rel["watch_end_s"]
        for a, b in zip(chain, chain[1:]):
            assert b["relieves"] == a["airframe"] and b["on_slot_s"] < a["leave_s"]   # no gap in the slot
    assert rel["watch_end_s"] - rel["watch_start_s"] == 7200.0
    head = next(x for x in out.splitlines() if x.startswith("relief "))
    assert f"{rel['airframes']} airframes for 6 slots" in head and "2.0 h watch on 40 min batteries" in head
    with Image.open(tmp_path / "p" / "relief.png") as im:
        assert im.format == "PNG" and im.size[1] > 0.45 * 100 * rel["airframes"]   # a row per airframe


def test_a_battery_shorter_than_the_trip_is_refused_in_one_line(tmp_path, capsys):
    sc = tmp_path / "short.toml"
    sc.write_text(WATCH.read_text().replace("endurance_s = 2400.0", "endurance_s = 700.0"))
    assert main(["plan", str(sc), "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("convoy-mav plan: error: aircraft.endurance_s: 700 s"), err
    assert not (tmp_path / "p").exists()
