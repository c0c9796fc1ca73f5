"""Typed, frozen configuration built from YAML: vehicle, controller and scenario files.

Every error names the file, the key and the reason; unknown keys are errors.
Angles are degrees in the files (``*_deg`` keys) and radians everywhere inside.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ._validate import as3
from .allocation import DEFAULT_MAX_CONDITION, METHODS, Allocator, QPSettings, strategy_class
from .controller import ControllerGains
from .errors import ConfigError, TuningError, UnderactuatedError
from .kinematics import as_transmitted
from .open_loop import ForceStep, OpenLoopSchedule
from .plant import FAULT_KINDS, Feedback, ThrusterFault
from .thrusters import Thruster, ThrusterConfig
from .timing import step_at
from .tuning import check_conditions, tune
from .vehicle import DOF, Current, VehicleModel, Wind, WindCoefficients, WindLoad

#: Where the default files are installed under a prefix (colcon's install
#: space, or a pip-installed environment): ``<prefix>/share/dp_core/config``.
SHARE_SUBDIR = Path("share") / "dp_core" / "config"


def config_dir_candidates() -> list[Path]:
    """Where the default vehicle and controller files are looked for, in order.

    1. The checkout this ``dp_core`` is imported from (an editable install: the
       checkout's ``config/`` is the package data, and edits to it take effect).
    2. ``share/dp_core/config`` under every prefix of ``AMENT_PREFIX_PATH`` (the
       ament index: a colcon install space), then under ``sys.prefix`` (a pip
       install). Never the current working directory.
    """
    import os
    import sys

    here = Path(__file__).resolve()
    candidates = []
    if here.parent.parent.name == "src" and (here.parents[2] / "src" / "package.xml").is_file():
        candidates.append(here.parents[2] / "config")
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    candidates += [Path(p) / SHARE_SUBDIR for p in prefixes]
    return candidates


def default_config_dir() -> Path:
    """The first candidate holding ``vehicle.yaml`` (else the first candidate: loading then names the missing file)."""
    candidates = config_dir_candidates()
    for directory in candidates:
        if (directory / "vehicle.yaml").is_file():
            return directory
    return candidates[0]


#: The project's default files, used when a scenario names none.
CONFIG_DIR = default_config_dir()
DEFAULT_VEHICLE = CONFIG_DIR / "vehicle.yaml"
DEFAULT_CONTROLLER = CONFIG_DIR / "controller.yaml"

_MISSING = object()


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads ``1.0e4`` as a float, as YAML 1.2 does (PyYAML's 1.1 resolver needs ``1.0e+4``)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


class _Section:
    """A mapping read key by key; :meth:`done` rejects whatever was not read."""

    def __init__(self, data: Any, file: Path, path: str = ""):
        if not isinstance(data, dict):
            raise ConfigError(f"expected a mapping, got {type(data).__name__}", file=str(file), key=path or None)
        self.data = data
        self.file = file
        self.path = path
        self.seen: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def error(self, name: str | None, reason: str) -> ConfigError:
        return ConfigError(reason, file=str(self.file), key=self.key(name) if name else (self.path or None))

    def raw(self, name: str, default: Any = _MISSING) -> Any:
        self.seen.add(name)
        if name not in self.data:
            if default is _MISSING:
                raise self.error(name, "required key is missing")
            return default
        return self.data[name]

    def number(
        self, name: str, default: Any = _MISSING, *, positive: bool = False, minimum: float | None = None
    ) -> float:
        value = self.raw(name, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(name, f"must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise self.error(name, f"must be finite, got {value}")
        if positive and not value > 0.0:
            raise self.error(name, f"must be > 0, got {value}")
        if minimum is not None and value < minimum:
            raise self.error(name, f"must be >= {minimum}, got {value}")
        return value

    def integer(self, name: str, default: Any = _MISSING, *, minimum: int = 1) -> int:
        value = self.raw(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"must be an integer, got {value!r}")
        if value < minimum:
            raise self.error(name, f"must be >= {minimum}, got {value}")
        return value

    def boolean(self, name: str, default: Any = _MISSING) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            raise self.error(name, f"must be true or false, got {value!r}")
        return value

    def string(self, name: str, default: Any = _MISSING) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str) or not value:
            raise self.error(name, f"must be a non-empty string, got {value!r}")
        return value

    def section(self, name: str, default: Any = _MISSING) -> _Section:
        return _Section(self.raw(name, default), self.file, self.key(name))

    def items(self, name: str, default: Any = _MISSING) -> list[_Section]:
        value = self.raw(name, default)
        if not isinstance(value, list):
            raise self.error(name, f"must be a list, got {type(value).__name__}")
        return [_Section(item, self.file, f"{self.key(name)}[{i}]") for i, item in enumerate(value)]

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.seen)
        if unknown:
            raise self.error(unknown[0], f"unknown key (known keys here: {', '.join(sorted(self.seen))})")


def _read(path: Path) -> _Section:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read file: {exc.strerror}", file=str(path)) from None
    try:
        data = yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        raise ConfigError(f"invalid YAML: {exc}", file=str(path)) from None
    return _Section(data if data is not None else {}, path)


def _rekey(exc: ConfigError, section: _Section) -> ConfigError:
    """Attach the file and the section path to an error raised by a core constructor."""
    key = exc.key
    if section.path and key:
        key = f"{section.path}.{key}"
    return ConfigError(exc.reason, file=str(section.file), key=key or section.path or None)


@dataclass(frozen=True)
class VehicleConfig:
    """The vehicle file: model (5)/(22), thrusters (8), allocation weights (9) and optional wind data."""

    model: VehicleModel
    thrusters: ThrusterConfig
    weights: tuple[float, ...]
    max_condition: float = DEFAULT_MAX_CONDITION
    source: str = ""
    #: Allocation strategy, a name of ``dp_core.allocation.METHODS``.
    method: str = "scaled"
    qp: QPSettings = QPSettings()
    #: The thrusters' force feedback (/dp/sim/thruster_force): present, noise, seed.
    feedback: Feedback = Feedback()
    #: Wind load coefficients (``wind:``), or None for a vehicle without wind data.
    wind: WindCoefficients | None = None
    #: The file named ``allocation.method``; False: ``method`` is the default, checked only where it runs.
    method_given: bool = True

    def allocator(self, method: str | None = None) -> Allocator:
        """A fresh allocator; ``method`` overrides the file's ``allocation.method``."""
        if method is None:
            check_vehicle_method(self)
        W = [[w if i == j else 0.0 for j, w in enumerate(self.weights)] for i in range(len(self.weights))]
        return Allocator(self.thrusters, W, self.max_condition, method or self.method, self.qp)

    def configurations(self) -> Allocator:
        """An allocator for its configurations alone (``B``, ``B†``, the AMS, full actuation), not to allocate.

        Those do not depend on the method, so any method these thrusters accept serves (the vehicle's own
        first): a node that only swaps or checks configurations must not fail on a method it never runs.
        """
        accepted = [name for name in METHODS if _accepts(name, self.thrusters)]
        return self.allocator(self.method if self.method in accepted else accepted[0])


@dataclass(frozen=True)
class ControllerConfig:
    """The controller file: Table 1 gains, or ``auto`` gains from rules (22)-(25)."""

    gains: ControllerGains
    auto: bool = False
    beta: float = 0.2
    rho: float = 0.99
    source: str = ""
    #: ``designed_for.T_v``: the model the gains were tuned for, when given
    #: (s, surge, sway, yaw); (20) and (21) are checked against it and (29)
    #: against the vehicle's own ``m`` and ``d``.
    design_T_v: tuple[float, float, float] | None = None


def load_vehicle(path: Path | str = DEFAULT_VEHICLE) -> VehicleConfig:
    root = _read(Path(path))
    model_sec = root.section("model")
    values: dict[str, dict[str, float]] = {}
    for dof in DOF:
        dof_sec = model_sec.section(dof)
        has_tk = "T_v" in dof_sec.data or "K_v" in dof_sec.data
        has_md = "mass" in dof_sec.data or "damping" in dof_sec.data
        if has_tk == has_md:
            raise dof_sec.error(None, "give either T_v and K_v, or mass and damping")
        if has_tk:
            T_v = dof_sec.number("T_v", positive=True)
            K_v = dof_sec.number("K_v", positive=True)
            values[dof] = {"mass": T_v / K_v, "damping": 1.0 / K_v}
        else:
            values[dof] = {
                "mass": dof_sec.number("mass", positive=True),
                "damping": dof_sec.number("damping", positive=True),
            }
        dof_sec.done()
    model_sec.done()
    model = VehicleModel(as3(values[d]["mass"] for d in DOF), as3(values[d]["damping"] for d in DOF))

    thrusters = []
    for item in root.items("thrusters"):
        name = item.string("name")
        direction = math.radians(item.number("direction_deg"))
        position = (item.number("x"), item.number("y"))
        lower, upper = item.number("lower"), item.number("upper")
        try:
            thrusters.append(Thruster(name, position, (math.cos(direction), math.sin(direction)), lower, upper))
        except ConfigError as exc:
            raise ConfigError(exc.reason, file=str(root.file), key=item.path) from None
        item.done()
    try:
        config = ThrusterConfig(tuple(thrusters))
    except ConfigError as exc:
        raise _rekey(exc, root) from None

    alloc = root.section("allocation", {})
    weights = alloc.raw("weights", [1.0] * len(config))
    if not isinstance(weights, list) or len(weights) != len(config):
        raise alloc.error("weights", f"must be a list of {len(config)} numbers (diagonal of W, one per thruster)")
    if not all(isinstance(w, (int, float)) and not isinstance(w, bool) and math.isfinite(w) and w > 0 for w in weights):
        raise alloc.error("weights", f"every weight must be finite and > 0 (W positive definite), got {weights}")
    max_condition = alloc.number("max_condition", DEFAULT_MAX_CONDITION, positive=True)
    method_given = "method" in alloc.data
    method = alloc.string("method", "scaled")
    # An explicit method is checked here; the default only where it runs (a scenario's or a tool's
    # choice replaces it, and the default must not veto that choice).
    if method_given:
        _check_method(method, config, alloc, "method")
    qp = _qp_settings(alloc)
    alloc.done()
    fb = root.section("feedback", {})
    feedback = Feedback(
        fb.boolean("present", True), fb.number("noise_std", 0.0, minimum=0.0), fb.integer("seed", 0, minimum=0)
    )
    fb.done()
    wind = _wind_coefficients(root.section("wind")) if "wind" in root.data else None
    root.seen.add("wind")
    root.done()
    vehicle = VehicleConfig(
        model,
        config,
        tuple(float(w) for w in weights),
        max_condition,
        str(root.file),
        method=method,
        qp=qp,
        feedback=feedback,
        wind=wind,
        method_given=method_given,
    )
    try:
        vehicle.configurations()
    except UnderactuatedError as exc:
        raise root.error("thrusters", str(exc)) from None
    return vehicle


def _check_method(method: str, thrusters: ThrusterConfig, section: _Section, key: str) -> None:
    """An unknown method, or limits the method cannot use, is an error naming the file and the key."""
    try:
        cls = strategy_class(method)
    except ConfigError as exc:
        raise section.error(key, exc.reason) from None
    try:
        cls.check_thrusters(thrusters)
    except ConfigError as exc:
        raise ConfigError(f"{section.key(key)} = {method}: {exc.reason}", file=str(section.file), key=exc.key) from None


def _accepts(method: str, thrusters: ThrusterConfig) -> bool:
    try:
        strategy_class(method).check_thrusters(thrusters)
    except ConfigError:
        return False
    return True


def check_vehicle_method(vehicle: VehicleConfig) -> None:
    """The method ``vehicle`` will run must accept its thrusters; a refused default says how to choose another."""
    try:
        strategy_class(vehicle.method).check_thrusters(vehicle.thrusters)
    except ConfigError as exc:
        if vehicle.method_given:
            raise
        raise ConfigError(
            f"allocation.method is not given, so the default {vehicle.method} runs, and it refuses these thrusters: "
            f"{exc.reason}; choose one in the vehicle file (allocation.method) or the scenario (allocation:)",
            file=vehicle.source or None,
            key=exc.key,
        ) from None


def with_method(vehicle: VehicleConfig, method: str) -> VehicleConfig:
    """``vehicle`` with its allocation method replaced; raises :class:`ConfigError` when it cannot be used."""
    cls = strategy_class(method)
    cls.check_thrusters(vehicle.thrusters)
    return dataclasses.replace(vehicle, method=method, method_given=True)


def _qp_settings(alloc: _Section) -> QPSettings:
    """``allocation.qp``: ``Q`` per DOF and ``epsilon`` of the qp method."""
    if "qp" not in alloc.data:
        alloc.seen.add("qp")
        return QPSettings()
    sec = alloc.section("qp")
    Q = sec.raw("Q", [1.0, 1.0, 1.0])
    if (
        not isinstance(Q, list)
        or len(Q) != 3
        or not all(isinstance(q, (int, float)) and not isinstance(q, bool) and math.isfinite(q) and q > 0 for q in Q)
    ):
        raise sec.error("Q", f"must be 3 finite numbers > 0 (surge, sway, yaw weights of |B u - tau|^2), got {Q!r}")
    epsilon = sec.number("epsilon", QPSettings().epsilon, positive=True)
    sec.done()
    return QPSettings(as3(float(q) for q in Q), epsilon)


def _wind_coefficients(sec: _Section) -> WindCoefficients:
    values = {}
    for name in ("area_frontal", "area_lateral", "length"):
        values[name] = sec.number(name, positive=True)
    for name in ("c_x", "c_y", "c_n"):
        values[name] = sec.number(name, minimum=0.0)
    sec.done()
    return WindCoefficients(**values)


def load_controller(path: Path | str = DEFAULT_CONTROLLER, vehicle: VehicleConfig | None = None) -> ControllerConfig:
    """Read a controller file; ``auto: true`` derives the gains from ``vehicle`` with (22)-(25)."""
    root = _read(Path(path))
    auto = root.boolean("auto", False)
    beta = root.number("beta", 0.2, positive=True)
    rho = root.number("rho", 0.99, positive=True)
    check = root.boolean("check_stability", True)
    if auto:
        if "gains" in root.data:
            raise root.error("gains", "must be omitted when auto: true (the gains are derived)")
        if "designed_for" in root.data:
            raise root.error("designed_for", "must be omitted when auto: true (the gains are tuned for this vehicle)")
        root.done()
        if vehicle is None:
            raise root.error("auto", "auto: true needs the vehicle model to tune against")
        try:
            gains = tune(vehicle.model.T_v, vehicle.model.K_v, beta=beta, rho=rho)
        except TuningError as exc:
            raise root.error("auto", str(exc)) from None
        return ControllerConfig(gains, True, beta, rho, str(root.file))
    design_T_v: tuple[float, float, float] | None = None
    if "designed_for" in root.data:
        design = root.section("designed_for")
        values = design.raw("T_v")
        if (
            not isinstance(values, list)
            or len(values) != 3
            or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0 for v in values
            )
        ):
            raise design.error("T_v", f"must be a list of 3 finite numbers > 0 (s, surge, sway, yaw), got {values!r}")
        design.done()
        design_T_v = as3(float(v) for v in values)
    root.seen.add("designed_for")
    gains_sec = root.section("gains")
    per_dof = {}
    for dof in DOF:
        dof_sec = gains_sec.section(dof)
        per_dof[dof] = (
            dof_sec.number("K_p", positive=True),
            dof_sec.number("T_I", positive=True),
            dof_sec.number("P", positive=True),
        )
        dof_sec.done()
    gains_sec.done()
    root.done()
    gains = ControllerGains(*(as3(per_dof[d][j] for d in DOF) for j in range(3)))
    if check and vehicle is not None:
        try:
            check_conditions(vehicle.model, gains, design_T_v)
        except TuningError as exc:
            raise root.error("gains", str(exc)) from None
    return ControllerConfig(gains, False, beta, rho, str(root.file), design_T_v)


@dataclass(frozen=True)
class Setpoint:
    """A set-point ``eta_ref = (n, e, psi)`` (m, m, rad) active from time ``t`` (s)."""

    t: float
    eta: tuple[float, float, float]


@dataclass(frozen=True)
class Fault:
    """A physical thruster fault from time ``t``; ``accommodate`` also swaps B/B† (§3.5).

    ``failed: false`` restores the thruster instead. ``kind`` is what the
    thruster does (see :class:`dp_core.plant.ThrusterFault`): ``failed``
    (0 N), ``stuck`` at ``force`` (N; ``None``: where it was) or ``degraded``
    to ``efficiency``. ``accommodate: false`` is an unannounced fault: only the
    physics change.
    """

    t: float
    thruster: str
    index: int
    accommodate: bool = False
    failed: bool = True
    kind: str = "failed"
    force: float | None = None
    efficiency: float = 0.0

    def physical(self) -> ThrusterFault | None:
        """What the plant does from this fault on; ``None`` for a restore."""
        return ThrusterFault(self.kind, self.force, self.efficiency) if self.failed else None

    @property
    def removes_column(self) -> bool:
        """True when the thruster no longer follows its command (failed or stuck)."""
        return self.failed and self.kind != "degraded"


@dataclass(frozen=True)
class Scenario:
    name: str
    duration: float
    control_rate: float
    sim_substeps: int
    anti_windup: bool
    current: Current
    initial: tuple[float, float, float]
    setpoints: tuple[Setpoint, ...]
    faults: tuple[Fault, ...]
    vehicle: VehicleConfig
    controller: ControllerConfig
    source: str = ""
    #: Thruster feedback of this run: the vehicle file's, with the scenario's overrides.
    feedback: Feedback = Feedback()
    #: true: the fault detector (dp_core.fdi) runs and accommodates what it confirms.
    fault_detection: bool = False
    #: The wind, or None (no ``wind:`` key: the paper's runs); needs the vehicle's wind data.
    wind: Wind | None = None
    #: ``open_loop:``: the controller is bypassed and ``tau_uc`` follows this schedule (identification).
    open_loop: OpenLoopSchedule | None = None
    #: The angles as the file gives them, in degrees: handed to the nodes
    #: verbatim so that they convert to radians exactly as the loader did.
    degrees: dict = field(default_factory=dict, compare=False)

    @property
    def dt(self) -> float:
        return 1.0 / self.control_rate

    @property
    def steps(self) -> int:
        """``N = duration * control_rate`` control steps, ``k = 0 .. N - 1``."""
        return round(self.duration * self.control_rate)

    def step_of(self, t: float) -> int:
        """The first control step ``k`` with ``t_k >= t`` (the rule of :mod:`dp_core.timing`)."""
        return step_at(t, self.control_rate)

    def setpoint_schedule(self) -> list[tuple[int, tuple[float, float, float]]]:
        """``(k, eta_ref)`` pairs: each set-point applies from step ``k`` on."""
        return [(self.step_of(sp.t), sp.eta) for sp in self.setpoints]

    def fault_schedule(self) -> list[tuple[int, Fault]]:
        return [(self.step_of(f.t), f) for f in self.faults]

    @property
    def wind_load(self) -> WindLoad | None:
        """The wind's load on this vehicle.

        None without a ``wind:`` key or in a calm (what the simulator node does too).
        """
        if self.wind is None or self.wind.speed == 0.0:
            return None
        if self.vehicle.wind is None:  # load_scenario refuses this; a Scenario built by hand may not
            raise ConfigError(f"{self.vehicle.source}: a wind needs the vehicle file's wind: section")
        return WindLoad(self.vehicle.wind, self.wind)


#: Why a scenario with wind cannot have the fault detector on.
WIND_WITH_DETECTION = (
    "fault detection is not supported in wind: the detector's motion channel models the current only, "
    "so the wind load would be read as a thruster fault; remove wind: (or give it speed 0) "
    "or set fault_detection: false"
)


def load_scenario(path: Path | str) -> Scenario:
    path = Path(path)
    root = _read(path)
    name = root.string("name")
    duration = root.number("duration", positive=True)
    control_rate = root.number("control_rate", positive=True)
    steps = duration * control_rate
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise root.error("duration", f"duration * control_rate = {steps} must be a whole number of steps")
    sim_substeps = root.integer("sim_substeps", 10)
    anti_windup = root.boolean("anti_windup", True)

    cur = root.section("current", {"speed": 0.0, "direction_deg": 0.0})
    direction_deg = cur.number("direction_deg")
    current = Current(cur.number("speed", minimum=0.0), math.radians(direction_deg))
    cur.done()

    wind, wind_deg = None, None
    if "wind" in root.data:
        wind_sec = root.section("wind")
        wind_deg = wind_sec.number("direction_deg")
        wind = Wind(wind_sec.number("speed", minimum=0.0), math.radians(wind_deg))
        wind_sec.done()
    root.seen.add("wind")

    init = root.section("initial", {"n": 0.0, "e": 0.0, "psi_deg": 0.0})
    psi_deg = init.number("psi_deg")
    initial = (init.number("n"), init.number("e"), math.radians(psi_deg))
    init.done()

    open_loop = None
    if "open_loop" in root.data:
        if "setpoints" in root.data:
            raise root.error("setpoints", "must be omitted with open_loop: (the controller's loops are bypassed)")
        force_steps: list[ForceStep] = []
        for item in root.items("open_loop"):
            step = ForceStep(item.number("t", minimum=0.0), (item.number("X"), item.number("Y"), item.number("N")))
            item.done()
            if force_steps and step.t <= force_steps[-1].t:
                raise item.error("t", f"open-loop times must increase, {step.t} follows {force_steps[-1].t}")
            if step.t > duration:
                raise item.error("t", f"force step at t = {step.t} s lies after the end ({duration} s)")
            force_steps.append(step)
        try:
            open_loop = OpenLoopSchedule(tuple(force_steps))
        except ConfigError as exc:
            raise _rekey(exc, root) from None
    root.seen.add("open_loop")

    setpoints: list[Setpoint] = []
    for item in root.items(
        "setpoints", [{"t": 0.0, **dict(zip(("n", "e"), initial[:2])), "psi_deg": math.degrees(initial[2])}]
    ):
        # The heading as the controller will receive it (a quaternion): see as_transmitted.
        eta_ref = (item.number("n"), item.number("e"), as_transmitted(math.radians(item.number("psi_deg"))))
        sp = Setpoint(item.number("t", minimum=0.0), eta_ref)
        item.done()
        if setpoints and sp.t <= setpoints[-1].t:
            raise item.error("t", f"set-point times must increase, {sp.t} follows {setpoints[-1].t}")
        if sp.t > duration:
            raise item.error("t", f"set-point at t = {sp.t} s lies after the end ({duration} s)")
        setpoints.append(sp)
    if not setpoints:
        raise root.error("setpoints", "at least one set-point is needed")

    vehicle_path = _relative(path, root.raw("vehicle", None), DEFAULT_VEHICLE, root, "vehicle")
    vehicle = load_vehicle(vehicle_path)
    if wind is not None and vehicle.wind is None:
        raise root.error(
            "wind", f"the vehicle file {vehicle.source} has no wind: section (areas, length, coefficients)"
        )
    controller_path = _relative(path, root.raw("controller", None), DEFAULT_CONTROLLER, root, "controller")
    method = root.raw("allocation", None)
    if method is not None:
        if not isinstance(method, str) or not method:
            raise root.error("allocation", f"must be the name of an allocation method, got {method!r}")
        _check_method(method, vehicle.thrusters, root, "allocation")
        vehicle = dataclasses.replace(vehicle, method=method, method_given=True)
    check_vehicle_method(vehicle)  # the method that will run: the scenario's, else the vehicle file's
    controller = load_controller(controller_path, vehicle)

    faults = []
    for item in root.items("faults", []):
        t = item.number("t", minimum=0.0)
        thruster = (
            item.string("thruster") if not isinstance(item.data.get("thruster"), int) else str(item.raw("thruster"))
        )
        try:
            index = vehicle.thrusters.index(thruster)
        except KeyError as exc:
            raise item.error("thruster", exc.args[0]) from None
        fault = _fault(item, t, vehicle.thrusters.names[index], index)
        item.done()
        if t > duration:
            raise item.error("t", f"fault at t = {t} s lies after the end ({duration} s)")
        faults.append((fault, item))
    feedback = Feedback(
        root.boolean("feedback_present", vehicle.feedback.present),
        root.number("feedback_noise", vehicle.feedback.noise_std, minimum=0.0),
        root.integer("feedback_seed", vehicle.feedback.seed, minimum=0),
    )
    fault_detection = root.boolean("fault_detection", False)
    if fault_detection and wind is not None and wind.speed > 0.0:
        raise root.error("fault_detection", WIND_WITH_DETECTION)
    root.done()
    _check_faults(faults, vehicle)
    return Scenario(
        name=name,
        duration=duration,
        control_rate=control_rate,
        sim_substeps=sim_substeps,
        anti_windup=anti_windup,
        current=current,
        initial=initial,
        degrees={"current.direction_deg": direction_deg, "initial.psi_deg": psi_deg, "wind.direction_deg": wind_deg},
        wind=wind,
        open_loop=open_loop,
        setpoints=tuple(setpoints),
        faults=tuple(f for f, _ in sorted(faults, key=lambda fi: fi[0].t)),
        vehicle=vehicle,
        controller=controller,
        source=str(path),
        feedback=feedback,
        fault_detection=fault_detection,
    )


def _fault(item: _Section, t: float, thruster: str, index: int) -> Fault:
    """One entry of ``faults``: kind and its keys, checked against each other."""
    accommodate = item.boolean("accommodate", False)
    failed = item.boolean("failed", True)
    kind = item.string("kind", "failed")
    if kind not in FAULT_KINDS:
        raise item.error("kind", f"must be one of {', '.join(FAULT_KINDS)}, got {kind!r}")
    force = None
    efficiency = 0.0
    if "force" in item.data:
        if kind != "stuck":
            raise item.error("force", f"only a stuck thruster holds a force; this fault is {kind}")
        force = item.number("force")
    if kind == "degraded":
        efficiency = item.number("efficiency")
        if not 0.0 < efficiency < 1.0:
            raise item.error(
                "efficiency", f"must lie in (0, 1) (fraction of the commanded force given), got {efficiency}"
            )
    elif "efficiency" in item.data:
        raise item.error("efficiency", f"only a degraded thruster has an efficiency; this fault is {kind}")
    return Fault(t, thruster, index, accommodate, failed, kind, force, efficiency)


def _relative(scenario: Path, value: Any, default: Path, root: _Section, key: str) -> Path:
    if value is None:
        return default
    if not isinstance(value, str) or not value:
        raise root.error(key, f"must be a path, got {value!r}")
    resolved = (scenario.parent / value).resolve()
    if not resolved.is_file():
        raise root.error(key, f"file {resolved} does not exist")
    return resolved


def _check_faults(faults: list[tuple[Fault, _Section]], vehicle: VehicleConfig) -> None:
    """Refuse a fault schedule that ever leaves the working or the accommodated set under-actuated."""
    allocator = vehicle.configurations()
    working = [True] * len(vehicle.thrusters)
    accommodated = [True] * len(vehicle.thrusters)
    for fault, item in sorted(faults, key=lambda fi: fi[0].t):
        # A stuck thruster no longer follows its command: it is lost for control like a failed one.
        working[fault.index] = not fault.removes_column
        if fault.accommodate:
            accommodated[fault.index] = not fault.removes_column
        for mask, what in ((working, "this fault"), (accommodated, "accommodating this fault")):
            try:
                allocator.configuration_for(mask)
            except UnderactuatedError as exc:
                raise item.error("thruster", f"{what} leaves the vehicle under-actuated: {exc}") from None
