"""Bringup: starting, supervising and recording a DP graph.

``dp-run`` (scenario, parameters, processes, warm spares, timeline, summary),
the recorder node, ``dp-status``, the marker visualizer, and ``dp-replay
--republish``. It starts the nodes of ``dp_sim`` and ``dp_control`` as
processes and imports neither.
"""
