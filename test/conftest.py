"""Suite-wide settings: DDS stays on loopback, and every test gets its own ROS_DOMAIN_ID."""

from __future__ import annotations

import itertools
import os

import pytest

# Before anything imports rclpy: no DDS traffic may leave this machine.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

# Domain ids 1..70 are handed out one per test, in turn (71..101 are the replay
# and report tests' own); a test's processes are all reaped before the next
# test starts, so no two live graphs ever share a domain. Under pytest-xdist
# (``make test`` runs two workers, a file at a time each) the range is split
# between the workers, so that tests running side by side never share one.
_POOL = range(1, 71)


def _worker_domains(worker: str, workers: int) -> range:
    index = int(worker[2:]) if worker.startswith("gw") else 0
    share = len(_POOL) // max(1, workers)
    return range(_POOL.start + index * share, _POOL.start + (index + 1) * share)


_DOMAINS = itertools.cycle(
    _worker_domains(os.environ.get("PYTEST_XDIST_WORKER", ""), int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
)

# The slowest files start first, so that two workers finish together instead of
# one of them ending the run alone on a long file it picked up last.
_SLOW_FIRST = (
    "test_installed.py",
    "test_report.py",
    "test_netns.py",
    "test_capability_cli.py",
    "test_reliability.py",
    "test_realtime.py",
    "test_cli.py",
    "test_fleet.py",
    "test_replay.py",
)


def pytest_collection_modifyitems(config, items):
    def rank(item):
        name = item.path.name
        return _SLOW_FIRST.index(name) if name in _SLOW_FIRST else len(_SLOW_FIRST)

    items.sort(key=rank)  # stable: the order within a file is kept


@pytest.fixture
def domain_id(monkeypatch) -> int:
    """A ROS_DOMAIN_ID of this test's own, set in the environment for it and its children."""
    value = next(_DOMAINS)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(value))
    return value
