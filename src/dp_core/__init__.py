"""Numpy-only core of constrained dynamic positioning with control allocation.

Perez & Donaire, "Constrained control design for dynamic positioning of marine
vehicles with control allocation". Paper symbols are kept (``eta``, ``nu``,
``tau``, ``B``, ``alpha``, ``T_v``, ``K_v``); equation numbers are the paper's.
This package never imports rclpy: the ROS nodes in ``dp_control`` and
``dp_sim`` are thin wrappers around it; ``dp_analysis`` reads its results.
"""

from .allocation import (
    Allocation,
    Allocator,
    AllocatorConfiguration,
    reconfigure,
    scaling_factor,
    weighted_pseudo_inverse,
)
from .config import (
    ControllerConfig,
    Fault,
    Scenario,
    Setpoint,
    VehicleConfig,
    load_controller,
    load_scenario,
    load_vehicle,
)
from .controller import ControllerGains, MotionController
from .errors import ConfigError, InputError, TuningError, UnderactuatedError
from .plant import Plant
from .rundata import RunData
from .simulation import ClosedLoop, simulate
from .thrusters import Thruster, ThrusterConfig, x_configuration
from .tuning import check_conditions, critical_gain, tune
from .vehicle import Current, VehicleModel

__all__ = [
    "Allocation",
    "Allocator",
    "AllocatorConfiguration",
    "ClosedLoop",
    "ConfigError",
    "ControllerConfig",
    "ControllerGains",
    "Current",
    "Fault",
    "InputError",
    "MotionController",
    "Plant",
    "RunData",
    "Scenario",
    "Setpoint",
    "Thruster",
    "ThrusterConfig",
    "TuningError",
    "UnderactuatedError",
    "VehicleConfig",
    "VehicleModel",
    "check_conditions",
    "critical_gain",
    "load_controller",
    "load_scenario",
    "load_vehicle",
    "reconfigure",
    "scaling_factor",
    "simulate",
    "tune",
    "weighted_pseudo_inverse",
    "x_configuration",
]
