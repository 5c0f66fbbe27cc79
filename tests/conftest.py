"""Shared fixtures: the paper's scenarios and their (cached) steady starts."""

import os
import tempfile

import pytest

# keep the steady-start disk cache of a test run out of the user's home
os.environ.setdefault("DRILL_ENV_CACHE", os.path.join(tempfile.gettempdir(), "drill_env_test_cache"))

from drill_env.sim.simulator import Scenario, steady_start  # noqa: E402

#: the longest test files, started first so that none is the tail of a parallel run
#: (pytest-xdist hands out whole files in collection order)
FIRST = ("test_reproducible.py", "test_tune.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(FIRST)}
    items.sort(key=lambda it: rank.get(it.path.name, len(FIRST)))  # (stable otherwise)


@pytest.fixture(scope="session")
def rigid():
    """The paper's critical point with the absorber at 100 %/100 % (effectively rigid)."""
    return Scenario.paper(kmr_pct=100, cmr_pct=100)


@pytest.fixture(scope="session")
def soft():
    """A soft, well-damped absorber (0.4 %/100 %): smooth drilling."""
    return Scenario.paper(kmr_pct=0.4, cmr_pct=100)


@pytest.fixture(scope="session")
def rigid_steady(rigid):
    return steady_start(rigid)
