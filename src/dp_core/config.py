"""Typed, frozen configuration built from YAML: vehicle, controller and scenario files.

Every error names the file, the key and the reason; unknown keys are errors.
Angles are degrees in the files (``*_deg`` keys) and radians everywhere inside.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .allocation import DEFAULT_MAX_CONDITION, Allocator
from .controller import ControllerGains
from .errors import ConfigError, TuningError, UnderactuatedError
from .kinematics import as_transmitted
from .timing import step_at
from .thrusters import Thruster, ThrusterConfig
from .tuning import check_conditions, tune
from .vehicle import DOF, Current, VehicleModel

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

    def number(self, name: str, default: Any = _MISSING, *, positive: bool = False, minimum: float | None = None) -> float:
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
    """The vehicle file: model (5)/(22), thrusters (8) and allocation weights (9)."""

    model: VehicleModel
    thrusters: ThrusterConfig
    weights: tuple[float, ...]
    max_condition: float = DEFAULT_MAX_CONDITION
    source: str = ""

    def allocator(self) -> Allocator:
        W = [[w if i == j else 0.0 for j, w in enumerate(self.weights)] for i in range(len(self.weights))]
        return Allocator(self.thrusters, W, self.max_condition)


@dataclass(frozen=True)
class ControllerConfig:
    """The controller file: Table 1 gains, or ``auto`` gains from rules (22)-(25)."""

    gains: ControllerGains
    auto: bool = False
    beta: float = 0.2
    rho: float = 0.99
    source: str = ""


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
            values[dof] = {"mass": dof_sec.number("mass", positive=True), "damping": dof_sec.number("damping", positive=True)}
        dof_sec.done()
    model_sec.done()
    model = VehicleModel(tuple(values[d]["mass"] for d in DOF), tuple(values[d]["damping"] for d in DOF))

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
    alloc.done()
    root.done()
    vehicle = VehicleConfig(model, config, tuple(float(w) for w in weights), max_condition, str(root.file))
    try:
        vehicle.allocator()
    except UnderactuatedError as exc:
        raise root.error("thrusters", str(exc)) from None
    return vehicle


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
        root.done()
        if vehicle is None:
            raise root.error("auto", "auto: true needs the vehicle model to tune against")
        try:
            gains = tune(vehicle.model.T_v, vehicle.model.K_v, beta=beta, rho=rho)
        except TuningError as exc:
            raise root.error("auto", str(exc)) from None
        return ControllerConfig(gains, True, beta, rho, str(root.file))
    gains_sec = root.section("gains")
    per_dof = {}
    for dof in DOF:
        dof_sec = gains_sec.section(dof)
        per_dof[dof] = (dof_sec.number("K_p", positive=True), dof_sec.number("T_I", positive=True), dof_sec.number("P", positive=True))
        dof_sec.done()
    gains_sec.done()
    root.done()
    gains = ControllerGains(*(tuple(per_dof[d][j] for d in DOF) for j in range(3)))
    if check and vehicle is not None:
        try:
            check_conditions(vehicle.model, gains)
        except TuningError as exc:
            raise root.error("gains", str(exc)) from None
    return ControllerConfig(gains, False, beta, rho, str(root.file))


@dataclass(frozen=True)
class Setpoint:
    """A set-point ``eta_ref = (n, e, psi)`` (m, m, rad) active from time ``t`` (s)."""

    t: float
    eta: tuple[float, float, float]


@dataclass(frozen=True)
class Fault:
    """A physical thruster fault from time ``t``; ``accommodate`` also swaps B/B† (§3.5).

    ``failed: false`` restores the thruster instead.
    """

    t: float
    thruster: str
    index: int
    accommodate: bool = False
    failed: bool = True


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

    init = root.section("initial", {"n": 0.0, "e": 0.0, "psi_deg": 0.0})
    psi_deg = init.number("psi_deg")
    initial = (init.number("n"), init.number("e"), math.radians(psi_deg))
    init.done()

    setpoints = []
    for item in root.items("setpoints", [{"t": 0.0, **dict(zip(("n", "e"), initial[:2])), "psi_deg": math.degrees(initial[2])}]):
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
    controller_path = _relative(path, root.raw("controller", None), DEFAULT_CONTROLLER, root, "controller")
    controller = load_controller(controller_path, vehicle)

    faults = []
    for item in root.items("faults", []):
        t = item.number("t", minimum=0.0)
        thruster = item.string("thruster") if not isinstance(item.data.get("thruster"), int) else str(item.raw("thruster"))
        try:
            index = vehicle.thrusters.index(thruster)
        except KeyError as exc:
            raise item.error("thruster", exc.args[0]) from None
        fault = Fault(t, vehicle.thrusters.names[index], index, item.boolean("accommodate", False), item.boolean("failed", True))
        item.done()
        if t > duration:
            raise item.error("t", f"fault at t = {t} s lies after the end ({duration} s)")
        faults.append((fault, item))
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
        degrees={"current.direction_deg": direction_deg, "initial.psi_deg": psi_deg},
        setpoints=tuple(setpoints),
        faults=tuple(f for f, _ in sorted(faults, key=lambda fi: fi[0].t)),
        vehicle=vehicle,
        controller=controller,
        source=str(path),
    )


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
    allocator = vehicle.allocator()
    working = [True] * len(vehicle.thrusters)
    accommodated = [True] * len(vehicle.thrusters)
    for fault, item in sorted(faults, key=lambda fi: fi[0].t):
        working[fault.index] = not fault.failed
        if fault.accommodate:
            accommodated[fault.index] = not fault.failed
        for mask, what in ((working, "this fault"), (accommodated, "accommodating this fault")):
            try:
                allocator.configuration_for(mask)
            except UnderactuatedError as exc:
                raise item.error("thruster", f"{what} leaves the vehicle under-actuated: {exc}") from None
