"""dp-run's one way of waiting: a predicate with a limit, checked against the node processes."""

from __future__ import annotations

import time

import pytest

from dp_bringup.waits import EXIT_TIMEOUT, RunError, Waiter


def test_a_condition_that_came_true_while_check_ran_long_is_no_timeout():
    # check() restarting a dead node can outlast a short wait (the real-time loop's 1.1 s tick);
    # the wait ends because its condition holds, not with exit 4.
    ready = time.monotonic() + 0.3
    waiter = Waiter(timeout=60.0, check=lambda: time.sleep(0.5))
    waiter.wait_for(lambda: time.monotonic() >= ready, "the next tick", timeout=0.2)


def test_a_condition_that_never_comes_true_times_out_with_exit_4():
    waiter = Waiter(timeout=60.0)
    start = time.monotonic()
    with pytest.raises(RunError, match="timed out after 0 s waiting for nothing") as info:
        waiter.wait_for(lambda: False, "nothing", timeout=0.2)
    assert info.value.exit_code == EXIT_TIMEOUT
    assert time.monotonic() - start >= 0.2


def test_a_failing_check_ends_the_wait_at_once():
    def check():
        raise RunError("node 'allocator' died")

    with pytest.raises(RunError, match="allocator"):
        Waiter(timeout=60.0, check=check).wait_for(lambda: False, "anything", timeout=30.0)
