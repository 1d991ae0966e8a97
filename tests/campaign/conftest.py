"""Fixtures of the campaign tests: the cheap runners are importable by every worker."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))


@pytest.fixture(autouse=True)
def _workers_import_the_test_runners(monkeypatch: pytest.MonkeyPatch) -> None:
    """Worker processes (spawned, or started by ``dask worker``) find ``_campaign_runners``."""
    old = os.environ.get("PYTHONPATH", "")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(p for p in (str(HERE), old) if p))
