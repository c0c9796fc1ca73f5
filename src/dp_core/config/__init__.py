"""Typed, frozen configuration built from YAML: vehicle, controller and scenario files.

Every error names the file, the key and the reason; unknown keys are errors.
Angles are degrees in the files (``*_deg`` keys) and radians everywhere inside.

The package's modules, one file kind each: :mod:`.files` (where the files
are), :mod:`.sections` (checked YAML), :mod:`.vehicle_file` (vehicle and
controller files), :mod:`.scenario_file` (scenarios). Import from here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from dp_core._lazy import lazy_getattr

from .files import (
    CONFIG_DIR,
    DEFAULT_CONTROLLER,
    DEFAULT_VEHICLE,
    SHARE_SUBDIR,
    config_dir_candidates,
    default_config_dir,
)
from .sections import MISSING, Loader, Section, read_section, rekey
from .vehicle_file import (
    ControllerConfig,
    VehicleConfig,
    check_vehicle_method,
    load_controller,
    load_vehicle,
    with_method,
    with_rate_limits,
)

if TYPE_CHECKING:
    from .scenario_file import (
        WIND_WITH_DETECTION,
        Fault,
        Scenario,
        Setpoint,
        detection_unsupported,
        load_scenario,
    )

#: The scenario file's names, imported on first use (PEP 562): a node reads its vehicle and
#: controller files only, and the scenario's sections (waves, sensors, observers) are most of
#: this package's import time.
_LAZY = {
    name: ".scenario_file"
    for name in ("WIND_WITH_DETECTION", "Fault", "Scenario", "Setpoint", "detection_unsupported", "load_scenario")
}


__getattr__ = lazy_getattr(__name__, globals(), _LAZY)


__all__ = [
    "SHARE_SUBDIR",
    "config_dir_candidates",
    "default_config_dir",
    "CONFIG_DIR",
    "DEFAULT_VEHICLE",
    "DEFAULT_CONTROLLER",
    "MISSING",
    "Loader",
    "Section",
    "read_section",
    "rekey",
    "VehicleConfig",
    "ControllerConfig",
    "load_vehicle",
    "check_vehicle_method",
    "with_method",
    "with_rate_limits",
    "load_controller",
    "Setpoint",
    "Fault",
    "Scenario",
    "WIND_WITH_DETECTION",
    "detection_unsupported",
    "load_scenario",
]
