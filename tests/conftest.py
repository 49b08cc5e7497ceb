"""Session-wide test settings.

The plan cache (planner.plan_cache) is pointed at a temporary directory for the whole session,
before any test runs, so that no test (nor any ``uavrelay`` subprocess a test starts: they inherit
the environment) reads or writes the user's real cache. Tests that need their own empty cache set
``UAVRELAY_CACHE_DIR`` again with ``monkeypatch.setenv``.
"""

from __future__ import annotations

import os
import shutil
import tempfile

from planner.plan_cache import CACHE_ENV

_SESSION_CACHE: str | None = None


def pytest_configure(config) -> None:
    global _SESSION_CACHE
    _SESSION_CACHE = tempfile.mkdtemp(prefix="uavrelay-test-plan-cache-")
    os.environ[CACHE_ENV] = _SESSION_CACHE


def pytest_unconfigure(config) -> None:
    if _SESSION_CACHE is not None:
        shutil.rmtree(_SESSION_CACHE, ignore_errors=True)
