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


@pytest.fixture
def netns_pair():
    """Two network namespaces joined by one veth pair (test/graph/netns.py); skips where they cannot be made."""
    from .netns import NetnsPair, Unavailable

    try:
        pair = NetnsPair.create()
    except Unavailable as exc:
        pytest.skip(f"no network namespaces here: {exc}")
    try:
        yield pair
    finally:
        pair.close()
