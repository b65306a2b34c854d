"""A PX4 crew plan whose release legs descend says it is not yet safe to fly: on PX4 SIH the legs
were flown 17-36 s slower than planned and two aircraft came 1.7 m apart (lab README)."""

from pathlib import Path

from convoy_mav.cli import main

PX4 = Path(__file__).resolve().parents[2] / "missions" / "px4.toml"


def test_px4_crew_plan_warns(tmp_path, capsys):
    sc = tmp_path / "px4-crew.toml"
    sc.write_text(PX4.read_text().replace("alt_amsl_m = 488.0\n", "alt_amsl_m = 488.0\ninterval_s = 30.0\n", 1))
    assert main(["plan", str(sc), "--out", str(tmp_path / "p")]) == 0
    err = capsys.readouterr().err
    line = next(x for x in err.splitlines() if "PX4 crew launch" in x)
    assert "not yet safe to fly" in line and "up to 120 m, uav4" in line, line


def test_px4_common_start_does_not(tmp_path, capsys):
    assert main(["plan", str(PX4), "--out", str(tmp_path / "p")]) == 0
    assert "PX4 crew launch" not in capsys.readouterr().err
