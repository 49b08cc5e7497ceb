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


# -- expensive results shared by several test modules, computed once per test run -------------------
import pytest  # noqa: E402  (after the session hooks above, which must not depend on it)


@pytest.fixture(scope="session")
def paper_uav_identification():
    """``flight_sim.identify.identify("paper_uav")``: JSBSim trims of the paper's airframe (several
    seconds; identify, log_fit, flight_wind and validation all compare against it)."""
    from flight_sim.identify import identify

    return identify("paper_uav")


@pytest.fixture(scope="session")
def aerosonde_identification():
    """``flight_sim.identify.identify("aerosonde")``."""
    from flight_sim.identify import identify

    return identify("aerosonde")


@pytest.fixture(scope="session")
def paper_algorithm1():
    """Algorithm 1 on the ``paper`` preset and the IterationRecords its progress callback saw, as
    ``(plan, records)`` (about 10 s; the algorithm and paper-flight tests share it)."""
    from planner.algorithms import algorithm1
    from planner.scenario import load_scenario

    records: list = []
    plan = algorithm1(load_scenario("paper"), progress=records.append)
    return plan, tuple(records)
