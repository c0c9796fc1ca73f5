"""Numpy-only core of constrained dynamic positioning with control allocation.

Perez & Donaire, "Constrained control design for dynamic positioning of marine
vehicles with control allocation". Paper symbols are kept (``eta``, ``nu``,
``tau``, ``B``, ``alpha``, ``T_v``, ``K_v``); equation numbers are the paper's.
This package never imports rclpy: the ROS nodes in ``dp_control`` and
``dp_sim`` are thin wrappers around it; ``dp_analysis`` reads its results.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from dp_core._lazy import lazy_getattr

if TYPE_CHECKING:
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

#: Where each public name lives. They are imported on first use (PEP 562), so that a node that
#: needs one module of the core does not import all of it at start-up.
_WHERE = {
    "Allocation": ".allocation",
    "Allocator": ".allocation",
    "AllocatorConfiguration": ".allocation",
    "ClosedLoop": ".simulation",
    "ConfigError": ".errors",
    "ControllerConfig": ".config",
    "ControllerGains": ".controller",
    "Current": ".vehicle",
    "Fault": ".config",
    "InputError": ".errors",
    "MotionController": ".controller",
    "Plant": ".plant",
    "RunData": ".rundata",
    "Scenario": ".config",
    "Setpoint": ".config",
    "Thruster": ".thrusters",
    "ThrusterConfig": ".thrusters",
    "TuningError": ".errors",
    "UnderactuatedError": ".errors",
    "VehicleConfig": ".config",
    "VehicleModel": ".vehicle",
    "check_conditions": ".tuning",
    "critical_gain": ".tuning",
    "load_controller": ".config",
    "load_scenario": ".config",
    "load_vehicle": ".config",
    "reconfigure": ".allocation",
    "scaling_factor": ".allocation",
    "simulate": ".simulation",
    "tune": ".tuning",
    "weighted_pseudo_inverse": ".allocation",
    "x_configuration": ".thrusters",
}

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


__getattr__ = lazy_getattr(__name__, globals(), _WHERE)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
