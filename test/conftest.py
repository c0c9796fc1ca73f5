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
# (``make test`` runs three workers, a group of files at a time each) the range is split
# between the workers, so that tests running side by side never share one.
_POOL = range(1, 71)


def _worker_domains(worker: str, workers: int) -> range:
    index = int(worker[2:]) if worker.startswith("gw") else 0
    share = len(_POOL) // max(1, workers)
    return range(_POOL.start + index * share, _POOL.start + (index + 1) * share)


_DOMAINS = itertools.cycle(
    _worker_domains(os.environ.get("PYTEST_XDIST_WORKER", ""), int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
)

# Files whose tests mostly wait on the wall clock (real-time graphs at 20 Hz, throttled links,
# partitions, the set-point CLI round trips): one xdist group of their own, which `make test` runs
# on a worker beside the CPU-bound files (two workers for them on two cores). A file is never
# split: its module fixtures and fixed domain ids stay on one worker.
_WALL_CLOCK = (
    "test_reliability.py",
    "test_realtime.py",
    "test_cli.py",
    "test_fleet.py",
    "test_netns.py",
    "test_bounded.py",
    "test_goto.py",
    "test_console_browser.py",
    "test_console_live.py",
)
WALL_CLOCK_GROUP = "wall-clock"

# The longest groups start first, so that the workers finish together instead of one of them
# ending the run alone on a long file it picked up last.
_SLOW_FIRST = (
    WALL_CLOCK_GROUP,
    "test_report.py",
    "test_installed.py",
    "test_soak.py",
    "test_detection.py",
    "test_capability.py",
    "test_lockstep.py",
    "test_capability_cli.py",
    "test_identify.py",
    "test_replay.py",
)


def _group(item) -> str:
    name = item.path.name
    return WALL_CLOCK_GROUP if name in _WALL_CLOCK else str(item.path.relative_to(item.config.rootpath))


def pytest_collection_modifyitems(config, items):
    def rank(item):
        group = _group(item)
        key = group if group == WALL_CLOCK_GROUP else item.path.name
        return _SLOW_FIRST.index(key) if key in _SLOW_FIRST else len(_SLOW_FIRST)

    for item in items:
        item.add_marker(pytest.mark.xdist_group(_group(item)))
    items.sort(key=rank)  # stable: the order within a file is kept


#: The CPU priority (nice) of the CPU-bound files' tests and of every process they start: on a
#: shared two-core host a real-time graph beside them must still get its steps on time.
CPU_BOUND_NICE = 10


@pytest.fixture(scope="module", autouse=True)
def _cpu_priority(request):
    """Real-time graph tests at the normal priority, CPU-bound ones below it (children inherit it).

    Module-scoped and autouse, so it is set before any module fixture starts a process. Going
    back up needs root (CAP_SYS_NICE); without it a worker stays where it is.
    """
    want = 0 if request.path.name in _WALL_CLOCK else CPU_BOUND_NICE
    try:
        if os.getpriority(os.PRIO_PROCESS, 0) != want:
            os.setpriority(os.PRIO_PROCESS, 0, want)
    except PermissionError:
        pass


@pytest.fixture
def domain_id(monkeypatch) -> int:
    """A ROS_DOMAIN_ID of this test's own, set in the environment for it and its children."""
    value = next(_DOMAINS)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(value))
    return value


_CPU_LOG = os.environ.get("DP_TEST_CPU_LOG")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """With DP_TEST_CPU_LOG=FILE, append each test's CPU (its own and its reaped children's) to FILE."""
    if not _CPU_LOG:
        yield
        return
    import json
    import resource
    import time

    def cpu():
        s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
        return s.ru_utime + s.ru_stime, c.ru_utime + c.ru_stime

    (s0, c0), w0 = cpu(), time.monotonic()
    yield
    (s1, c1), w1 = cpu(), time.monotonic()
    with open(_CPU_LOG, "a", encoding="utf-8") as log:
        log.write(json.dumps({"test": item.nodeid, "wall": w1 - w0, "self": s1 - s0, "children": c1 - c0}) + "\n")
