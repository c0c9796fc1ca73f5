"""Suite-wide settings: DDS stays on loopback, and every test gets its own ROS_DOMAIN_ID."""

from __future__ import annotations

import itertools
import os

import pytest

# Before anything imports rclpy: no DDS traffic may leave this machine.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

# Domain ids 1..70 are handed out one per test, in turn (71..101 are the replay
# and report tests' own); a test's processes are all reaped before the next
# test starts, so no two live graphs ever share a domain.
_DOMAINS = itertools.cycle(range(1, 71))


@pytest.fixture
def domain_id(monkeypatch) -> int:
    """A ROS_DOMAIN_ID of this test's own, set in the environment for it and its children."""
    value = next(_DOMAINS)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(value))
    return value
