from __future__ import annotations

import pytest

from .helpers import write_bag


@pytest.fixture(scope="session")
def tiny_bag(tmp_path_factory):
    """A small lock-step bag (test/console/helpers.py: write_bag), written once for the session."""
    return write_bag(tmp_path_factory.mktemp("console") / "bag")
