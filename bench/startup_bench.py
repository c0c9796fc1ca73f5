"""``startup`` section of ``make bench``: the cost of bringing a graph up and down.

``dp-run`` on paper-1 shortened to 2 s of simulated time (40 lock-step steps,
its set-point times scaled with it), so that start-up and shutdown are nearly all of the run: the CPU
(user + system of ``dp-run`` and every process under it) and the wall time of
each run, alternately with its nodes forked from the fork server
(``dp_bringup.forkserver``, the default) and started with ``python -m``
(``DP_FORK_SERVER=0``). Medians of the runs of each; the ratio is of the two
medians, measured side by side.
"""

from __future__ import annotations

import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: Simulated seconds of the short run.
DURATION_S = 2.0


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def one_run(scenario: Path, out: Path, env: dict) -> tuple[float, float] | None:
    """(CPU s, wall s) of one ``dp-run``, or None if it failed."""
    cpu0, wall0 = _children_cpu_s(), time.monotonic()
    argv = [sys.executable, "-m", "dp_bringup.run", str(scenario), "--out", str(out), "--force", "--no-progress"]
    proc = subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    wall, cpu = time.monotonic() - wall0, _children_cpu_s() - cpu0
    return (cpu, wall) if proc.returncode == 0 else None


def run(res: dict, quick: bool, workdir: Path, domain_id: int, child_env, scaled_scenario) -> None:
    """``child_env`` and ``scaled_scenario``: run_bench's (a child's environment; paper-1 at another length)."""
    scenario = scaled_scenario(workdir / "startup.yaml", control_rate=20.0, duration=DURATION_S)
    rounds = 2 if quick else 5
    runs: dict[str, list[tuple[float, float]]] = {"fork_server": [], "python_m": []}
    failed = 0
    for i in range(rounds):
        for kind, switch in (("fork_server", "1"), ("python_m", "0")):
            got = one_run(scenario, workdir / f"startup-{kind}-{i}", child_env(domain_id, DP_FORK_SERVER=switch))
            if got is None:
                failed += 1
            else:
                runs[kind].append(got)
    res["graph_start_runs"] = {k: [[round(c, 3), round(w, 3)] for c, w in v] for k, v in runs.items()}
    res["graph_start_failed_runs"] = failed
    for kind, suffix in (("fork_server", ""), ("python_m", "_no_fork_server")):
        cpu = [c for c, _ in runs[kind]]
        wall = [w for _, w in runs[kind]]
        res[f"graph_start_cpu_s{suffix}"] = statistics.median(cpu) if cpu else None
        res[f"graph_start_wall_s{suffix}"] = statistics.median(wall) if wall else None
    with_server, without = res["graph_start_cpu_s"], res["graph_start_cpu_s_no_fork_server"]
    res["graph_start_cpu_ratio"] = without / with_server if with_server and without else None
