"""Fixtures for the mission/export tests (helpers live in mission_fixtures.py)."""

from __future__ import annotations

import pytest

from mission_fixtures import export_all


@pytest.fixture(scope="session")
def exported(tmp_path_factory):
    return export_all(tmp_path_factory.mktemp("plans"))
