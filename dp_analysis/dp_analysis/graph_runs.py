"""A scenario through the node graph from the offline tools: ``dp-run`` as a reaped subprocess.

The experiments (:mod:`dp_analysis.paper`, :mod:`dp_analysis.methods`,
:mod:`dp_analysis.identify`) run the graph this way, so that nothing here
imports rclpy or :mod:`dp_bringup`. ``dp_bringup`` depends on this package,
not the other way round: where it is not installed, :func:`run_graph` raises
:class:`GraphUnavailable` naming it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from importlib.util import find_spec
from pathlib import Path

from dp_graph.domain import discovery_defaults

#: The module that ``dp-run`` is.
DP_RUN_MODULE = "dp_bringup.run"


class GraphUnavailable(RuntimeError):
    """dp-run (package dp_bringup) is not installed beside dp_analysis."""


def require_graph() -> None:
    """Raise :class:`GraphUnavailable` unless dp-run can be started from here."""
    if find_spec(DP_RUN_MODULE.split(".")[0]) is None:
        raise GraphUnavailable("running the graph needs dp-run: install the package dp_bringup beside dp_analysis")


def run_graph(
    scenario_file: Path,
    out: Path,
    domain_id: int | None,
    timeout: float,
    namespace: str = "",
    params: Path | None = None,
    stream: bool = False,
    progress: bool = False,
) -> tuple[int, str, float]:
    """One ``dp-run`` subprocess: ``(exit code, its output, wall time)``; always reaped.

    ``params``: a ``dp-run --params`` file of node parameters. ``stream``: its
    output goes to our stderr as it comes (and is not returned) instead of
    being collected. ``progress``: dp-run draws its progress bar (with ``stream``).
    """
    require_graph()
    argv = [
        sys.executable,
        "-m",
        DP_RUN_MODULE,
        str(scenario_file),
        "--out",
        str(out),
        "--timeout",
        str(timeout),
    ]
    if not progress:
        argv.append("--no-progress")
    if namespace:
        argv += ["--namespace", namespace]
    if domain_id is not None:
        argv += ["--domain-id", str(domain_id)]
    if params is not None:
        argv += ["--params", str(params)]
    env = discovery_defaults(dict(os.environ))
    start = time.monotonic()
    proc = subprocess.Popen(
        argv,
        stdin=subprocess.DEVNULL,
        stdout=sys.stderr if stream else subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env=env,
    )
    try:
        output, _ = proc.communicate()
    finally:
        if proc.poll() is None:  # interrupted: let dp-run stop its nodes, then make sure
            proc.send_signal(signal.SIGINT)
            try:
                # Longer than dp-run's own force-exit after a signal (15 s), so it ends by itself.
                proc.wait(20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    return proc.returncode, (output or b"").decode(errors="replace"), time.monotonic() - start


def run_logged(scenario_file, out_dir, domain_id, timeout: float, namespace: str = "") -> tuple[str | None, float]:
    """:func:`run_graph`, its output kept in ``out_dir/dp-run.log``: ``(error or None, wall time s)``.

    The error names the exit code, the log and the output's last five lines.
    """
    code, output, wall = run_graph(scenario_file, out_dir, domain_id, timeout, namespace)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "dp-run.log").write_text(output)
    if code == 0:
        return None, wall
    tail = "\n".join(output.strip().splitlines()[-5:])
    return f"dp-run exited with code {code} ({out_dir / 'dp-run.log'}): {tail}", wall
