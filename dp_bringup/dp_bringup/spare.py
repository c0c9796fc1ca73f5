"""``python -m dp_bringup.spare MODULE ARGS...``: a warm spare of a node process for ``dp-run --respawn``.

A restarted node spends most of its way back importing (Python, numpy, rclpy
and the message packages: 1 to 4 s on a loaded 2-core host) and being found
by the other processes' DDS participants. A spare does both ahead of time:
it imports the node's module, initialises rclpy with the node's arguments and
creates a hidden node, ``_spare_<node>``, with no topics or services (so its
participant is discovered by the graph, and nothing can mistake it for the
node it stands in for). Then it waits, idle. When its node dies, ``dp-run``
writes one line to the spare's stdin and the spare runs ``MODULE.main(ARGS)``,
the entry point ``python -m MODULE ARGS`` runs, with the same parameters: the
node is created in the participant the graph already knows, and only its
topics and services remain to be matched.

While it waits its process name (``/proc/PID/comm``) is ``spare:<node>``;
once it runs, ``<node>`` (both cut to 15 characters, the kernel's limit), so
that ``ps`` and the tests tell a waiting spare from the node it became. End of
stdin (``dp-run`` gone) or SIGINT/SIGTERM while waiting: exit 0 at once.
"""

from __future__ import annotations

import ctypes
import importlib
import signal
import sys
import time

_PR_SET_NAME = 15
#: The line ``dp-run`` sends to turn a spare into its node.
GO = "run"
#: What a spare prints (to its node's log) once its imports are done.
READY = "spare ready"


def set_process_name(name: str) -> None:
    """``/proc/self/comm`` (what ``ps -o comm`` and ``top`` show), cut to the kernel's 15 characters."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_NAME, name.encode()[:15], 0, 0, 0)
    except OSError:
        pass


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        print("usage: python -m dp_bringup.spare MODULE [ARGS...]", file=sys.stderr)
        return 2
    module_name, args = argv[0], argv[1:]
    node = module_name.rsplit(".", 1)[-1]
    set_process_name(f"spare:{node}")
    # Waiting, a spare ends on SIGTERM as on SIGINT (dp-run's reaper sends both).
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    holder = None
    try:
        module = importlib.import_module(module_name)  # numpy, rclpy, the messages, dp_core: the slow part
        holder = _join_graph(module, [module.__file__ or module_name, *args], node)
        print(f"{READY}: {module_name} imported, participant discovered", flush=True)
        line = sys.stdin.readline()
    except KeyboardInterrupt:
        _leave(holder)
        return 0
    if line.strip() != GO:
        _leave(holder)
        return 0  # stdin closed: dp-run is gone or does not need us
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the node installs its own handlers (dp_graph.ros.main)
    set_process_name(node)
    print(f"spare: running {module_name} from {time.time():.3f}", flush=True)
    sys.argv = [module.__file__ or module_name, *args]
    return module.main(sys.argv)


def _join_graph(module, argv: list[str], node: str):
    """Initialise rclpy with the node's arguments and make this process's DDS participant now.

    A participant is made with a context's first node. A new participant must
    first be found by every other (SPDP), then its endpoints matched (SEDP);
    a spare that has done the first part ahead only needs the second once its
    node is created. The holder is a hidden node (leading ``_``) with no
    endpoints of its own, kept for the process's life: destroying a context's
    last node would end the participant.
    """
    import rclpy
    from rclpy.node import Node

    rclpy.init(args=argv, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    return Node(f"_spare_{node}", enable_rosout=False, start_parameter_services=False)


def _leave(holder) -> None:
    if holder is None:
        return
    import rclpy

    holder.destroy_node()
    if rclpy.ok():
        rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
