"""No dead code in the packages: vulture finds nothing but what only ROS, argparse or a dataclass reads.

Usage in test/ and bench/ counts (vulture is given them too): a helper the tests exercise is API.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("src", "dp_graph", "dp_control", "dp_sim", "dp_bringup", "dp_analysis", "dp_console")

#: (file, name) that vulture cannot see used, and why.
USED_UNSEEN = {
    ("dp_bringup/dp_bringup/signals.py", "signum"),  # a signal handler's signature
    ("dp_control/dp_control/cli.py", "setpoint_main"),  # the dp-setpoint entry point (pyproject)
    ("dp_control/dp_control/fault_detector.py", "last_action"),  # a FaultDetectorStatus message field
    ("dp_graph/dp_graph/ros.py", "integer_range"),  # ParameterDescriptor fields, read by ROS
    ("dp_graph/dp_graph/ros.py", "floating_point_range"),
    ("src/dp_core/tuning.py", "omega_at_min"),  # a field of the positive-realness result
    ("src/dp_core/__init__.py", "__getattr__"),  # a package's names imported on first use (PEP 562)
    ("src/dp_core/__init__.py", "__dir__"),
    ("src/dp_core/config/__init__.py", "__getattr__"),
}


def test_vulture_finds_only_what_ros_argparse_and_dataclasses_read():
    res = subprocess.run(
        [sys.executable, "-m", "vulture", *PACKAGES, "test", "bench", "tools", "--min-confidence", "60"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert res.returncode in (0, 3), res.stderr  # 3: vulture found something
    found = set()
    for line in res.stdout.splitlines():
        m = re.match(r"(\S+?):\d+: unused \w+(?: \w+)? '([^']+)'", line)
        assert m, line
        path, name = m.groups()
        if path.startswith(PACKAGES) and not path.endswith("setup.py"):
            found.add((path, name))
    assert found <= USED_UNSEEN, sorted(found - USED_UNSEEN)


def test_no_parameter_that_nothing_reads():
    import inspect

    from dp_bringup.runner_node import RunnerNode
    from dp_core import capability
    from dp_core.allocation.direct import Direct
    from dp_core.allocation.strategies import Strategy

    def params(f):
        return [p for p in inspect.signature(f).parameters if p != "self"]

    assert params(RunnerNode.setpoint_acknowledged) == []
    assert params(capability.check_current) == ["current_speed"]
    assert params(Direct.__init__) == ["authority"] and params(Strategy.__init__) == ["authority"]
