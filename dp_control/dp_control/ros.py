"""The nodes' shared plumbing and the graph contract now live in :mod:`dp_graph.ros`.

Kept so that ``from dp_control import ros`` goes on working for the nodes of
this package and for scripts; it is the same module's names.
"""

from dp_graph.ros import *  # noqa: F401,F403
from dp_graph.ros import ParameterRangeError, Rejections, declare, declare_common, declare_double_array, main  # noqa: F401
