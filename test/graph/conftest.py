from __future__ import annotations

import pytest

from .helpers import Processes


@pytest.fixture
def procs():
    """Processes started by the test; at teardown every one of them and their nodes is reaped."""
    tracker = Processes()
    try:
        yield tracker
    finally:
        leftovers = tracker.reap()
        assert not leftovers, f"processes outlived their test and had to be killed: {leftovers}"
