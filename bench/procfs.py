"""What the benchmarks read from /proc about the node processes: peak RSS and CPU time."""

from __future__ import annotations

import os


def status_kb(pid: int, key: str) -> int | None:
    """A ``/proc/PID/status`` field in kB (e.g. ``VmHWM``, the peak RSS), or None if gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def vm_hwm_mb(pid: int) -> float | None:
    """Peak resident set size of a process, in MB."""
    kb = status_kb(pid, "VmHWM")
    return None if kb is None else kb / 1024.0


def cpu_seconds(pid: int) -> float | None:
    """utime + stime of a process, from /proc/PID/stat."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def thread_cpu_seconds(pid: int) -> dict[str, float]:
    """utime + stime of each thread of a process, summed by thread name (``comm``, digits dropped).

    Fast DDS names its threads (``dds.shm.7411``, ``dds.udp.7400``, ``dds.ev.0``,
    ...); the number is a port or an index, so threads of one kind are summed.
    The Python interpreter's threads are ``python`` unless renamed.
    """
    tick = os.sysconf("SC_CLK_TCK")
    out: dict[str, float] = {}
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for tid in tids:
        try:
            with open(f"/proc/{pid}/task/{tid}/stat") as f:
                text = f.read()
        except OSError:
            continue
        comm = text[text.index("(") + 1 : text.rindex(")")]
        fields = text.rsplit(")", 1)[1].split()
        name = comm.rstrip("0123456789").rstrip(".")
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / tick
    return out
