"""Shared test fixtures. Network tests use 127.0.0.1 only, on ports picked here."""

from __future__ import annotations

from pathlib import Path

import pytest
from sitl_net import free_tcp_port, free_udp_port  # noqa: F401  (re-exported for fixtures)

REPO = Path(__file__).resolve().parents[1]
MISSIONS = REPO / "missions"
SHARED = REPO.parent / "shared"
ARDUPLANE_LOGS = SHARED / "data" / "arduplane"


@pytest.fixture
def udp_port() -> int:
    return free_udp_port()


@pytest.fixture
def arduplane_logs() -> Path:
    if not ARDUPLANE_LOGS.is_dir():
        pytest.skip(f"ArduPlane logs not found at {ARDUPLANE_LOGS}")
    return ARDUPLANE_LOGS


def common_start_copy(src: Path, dest_dir: Path) -> Path:
    """The scenario `src` with its crew launch cadence ([launch] interval_s) taken out: every
    aircraft started at T0, for tests of the missions' own timing (missions/default.toml now
    launches one at a time, as a crew does)."""
    lines = [ln for ln in Path(src).read_text().splitlines() if not ln.strip().startswith("interval_s")]
    dest = Path(dest_dir) / f"{Path(src).stem}.toml"
    dest.write_text("\n".join(lines) + "\n")
    return dest


@pytest.fixture
def default_common(tmp_path) -> Path:
    """missions/default.toml launched all at T0 (see common_start_copy)."""
    d = tmp_path / "common-scenario"
    d.mkdir()
    return common_start_copy(MISSIONS / "default.toml", d)
