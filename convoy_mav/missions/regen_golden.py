"""Regenerate the golden plan directories under missions/examples/ (one scenario per autopilot).

    python -m convoy_mav.missions.regen_golden            # from the repository root

Each `missions/examples/<scenario>/` is exactly what `convoy-mav plan missions/<scenario>.toml
--out DIR` writes (plan.png included). sitl_tests/missions/test_export.py rebuilds them and
compares the mission and map files byte for byte, and plan.json as JSON.
"""

from __future__ import annotations

import sys
from pathlib import Path

GOLDEN_SCENARIOS = ("default", "px4")     # ArduPilot, PX4


def regenerate(repo: Path) -> list[Path]:
    from convoy_mav.export import write_plan_dir
    from convoy_mav.plan import make_plan
    from convoy_mav.scenario import load_scenario

    out = []
    for name in GOLDEN_SCENARIOS:
        plan = make_plan(load_scenario(repo / "missions" / f"{name}.toml"))
        dest = repo / "missions" / "examples" / name
        write_plan_dir(plan, dest)
        out.append(dest)
    return out


def main(argv: list[str] | None = None) -> int:
    repo = Path(__file__).resolve().parents[2]
    for d in regenerate(repo):
        print(f"wrote {d}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
