"""The simulated vessel: the vehicle simulator node (``vehicle_sim``), its plant and its drives.

It integrates :mod:`dp_core`'s vehicle model on the thruster forces it is
commanded, and publishes the true state on ``dp/sim/odom``. It imports nothing
from ``dp_control``, ``dp_bringup`` or ``dp_analysis``.
"""
