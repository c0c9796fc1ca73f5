"""The scenario file: the vehicle and controller it names, the environment, the set-points, faults and timeline."""

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ConfigError, UnderactuatedError
from ..geofence import Geofence
from ..kinematics import as_transmitted
from ..observer import NavigationSettings, Navigator
from ..open_loop import ForceStep, OpenLoopSchedule
from ..plant import FAULT_KINDS, Feedback, ThrusterFault
from ..sensors import SensorFault
from ..timing import step_at
from ..vehicle import Current, Wind, WindLoad
from ..waves import SeaState
from .files import DEFAULT_CONTROLLER, DEFAULT_VEHICLE
from .navigation_file import check_sensor_rates, navigation_settings, sensor_faults
from .sections import Section, read_section, rekey
from .vehicle_file import (
    ControllerConfig,
    VehicleConfig,
    check_method,
    check_vehicle_method,
    load_controller,
    load_vehicle,
)
from .wave_file import sea_state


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
    #: The sea state (``waves:``), or None: a flat sea; needs the vehicle's wave data.
    waves: SeaState | None = None
    #: ``navigation:``: the observer and its checks; None: navigation passes the true state through.
    navigation: NavigationSettings | None = None
    #: ``sensor_faults:``: the sensors' timeline (lost, frozen, jump, ok).
    sensor_faults: tuple[SensorFault, ...] = ()
    #: ``geofence:``: where a set-point may lie (the controller refuses any other); None: anywhere.
    geofence: Geofence | None = None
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


#: Why a coupled vessel without thruster feedback cannot have the fault detector on.
COUPLED_WITH_DETECTION = (
    "fault detection on a vessel of model.kind {kind} needs the thruster feedback: the detector's motion "
    "channel predicts with the per-DOF first-order model, and the coupling would be read as a thruster fault; "
    "set feedback_present: true or fault_detection: false"
)


#: Why thrusters with drives (lag, rate limit) cannot have the fault detector on (yet).
DRIVES_WITH_DETECTION = (
    "fault detection with thruster drives (time_constant, rate_limit) needs the thruster feedback: the "
    "feedback channel predicts the lagged force, but the motion channel takes the force as held over a step "
    "and would read the lag as a fault; set feedback_present: true or fault_detection: false"
)


def motion_channel_applies(vehicle: VehicleConfig) -> bool:
    """True if the detector's motion channel models this vessel: first-order, fixed instant thrusters.

    Elsewhere (a coupled model, thruster drives, azimuths) the detector runs on
    the thruster feedback alone (:class:`dp_core.fdi.FaultDetector`).
    """
    t = vehicle.thrusters
    return vehicle.model.kind == "first_order" and not t.dynamic and not t.azimuths


def detection_unsupported(vehicle: VehicleConfig, windy: bool, feedback: bool = True) -> str | None:
    """Why the fault detector cannot run on ``vehicle`` (in a wind if ``windy``, ``feedback`` present or not), or None."""
    if motion_channel_applies(vehicle):
        return WIND_WITH_DETECTION if windy else None
    if feedback:
        return None  # the feedback channel alone, whatever the model and the environment
    if vehicle.thrusters.dynamic:
        return DRIVES_WITH_DETECTION
    if vehicle.model.kind != "first_order":
        return COUPLED_WITH_DETECTION.format(kind=vehicle.model.kind)
    return AZIMUTHS_WITH_DETECTION


AZIMUTHS_WITH_DETECTION = (
    "fault detection with azimuth thrusters needs the thruster feedback: the detector's motion channel takes "
    "each thruster's column of B as fixed, and a turning azimuth's change of column would be read as a fault; "
    "set feedback_present: true or fault_detection: false"
)


def _rate_limits(vehicle: VehicleConfig, root: Section) -> VehicleConfig:
    """``allocation_rate_limits``: whether the azimuths' qp is told the drives' rate limits (the vehicle file's by default)."""
    told = root.raw("allocation_rate_limits", None)
    if told is None:
        return vehicle
    if not isinstance(told, bool):
        raise root.error("allocation_rate_limits", f"must be true or false, got {told!r}")
    if not vehicle.thrusters.azimuths or vehicle.method != "qp":
        raise root.error(
            "allocation_rate_limits",
            "applies to the qp method on a vessel with azimuth thrusters; "
            f"this run allocates with {vehicle.method} and {len(vehicle.thrusters.azimuths)} azimuths",
        )
    return dataclasses.replace(vehicle, qp=dataclasses.replace(vehicle.qp, rate_limits=told))


def _check_lags(vehicle, h: float, root: Section) -> None:
    """Refuse a thruster lag that the plant's RK4 substep ``h`` (s) cannot resolve."""
    for thruster in vehicle.thrusters.thrusters:
        if 0.0 < thruster.angle_time_constant < h:
            raise root.error(
                "sim_substeps",
                f"thruster {thruster.name}'s angle_time_constant {thruster.angle_time_constant:g} s is shorter than "
                f"the plant's RK4 substep 1 / (control_rate * sim_substeps) = {h:g} s; raise sim_substeps",
            )
        if 0.0 < thruster.time_constant < h:
            raise root.error(
                "sim_substeps",
                f"thruster {thruster.name}'s time_constant {thruster.time_constant:g} s is shorter than the "
                f"plant's RK4 substep 1 / (control_rate * sim_substeps) = {h:g} s; raise sim_substeps",
            )


def load_scenario(path: Path | str) -> Scenario:
    path = Path(path)
    root = read_section(path)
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
    sea = sea_state(root)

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
            raise rekey(exc, root) from None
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
    geofence = _geofence(root, setpoints)

    vehicle_path = _relative(path, root.raw("vehicle", None), DEFAULT_VEHICLE, root, "vehicle")
    vehicle = load_vehicle(vehicle_path)
    _check_lags(vehicle, 1.0 / (control_rate * sim_substeps), root)
    if wind is not None and vehicle.wind is None:
        raise root.error(
            "wind", f"the vehicle file {vehicle.source} has no wind: section (areas, length, coefficients)"
        )
    if sea is not None and vehicle.waves is None:
        raise root.error(
            "waves", f"the vehicle file {vehicle.source} has no wave_drift: and wave_motion: sections (wave data)"
        )
    navigation = navigation_settings(root)
    if navigation is not None:
        if not vehicle.sensors:
            raise root.error("navigation", f"the vehicle file {vehicle.source} has no sensors: to navigate by")
        check_sensor_rates(vehicle.sensors, control_rate, vehicle.source)
        try:  # the observer's own checks on this vessel (its error dynamics' stability)
            Navigator(navigation, vehicle.model, vehicle.sensors, control_rate, (0.0, 0.0, 0.0))
        except ConfigError as exc:
            raise root.error(f"navigation.{exc.key}" if exc.key else "navigation", exc.reason) from None
    if navigation is not None and root.data.get("fault_detection"):
        raise root.error("fault_detection", "the fault detector is not supported with navigation: (an observer) yet")
    faults_of_sensors = sensor_faults(root, vehicle.sensors, duration)
    if faults_of_sensors and navigation is None:
        raise root.error("sensor_faults", "sensors act only with navigation: (an observer or passthrough)")
    controller_path = _relative(path, root.raw("controller", None), DEFAULT_CONTROLLER, root, "controller")
    method = root.raw("allocation", None)
    if method is not None:
        if not isinstance(method, str) or not method:
            raise root.error("allocation", f"must be the name of an allocation method, got {method!r}")
        check_method(method, vehicle.thrusters, root, "allocation")
        vehicle = dataclasses.replace(vehicle, method=method, method_given=True)
    check_vehicle_method(vehicle)  # the method that will run: the scenario's, else the vehicle file's
    vehicle = _rate_limits(vehicle, root)
    controller = load_controller(controller_path, vehicle)
    if controller.bias_feedforward and (navigation is None or navigation.observer == "passthrough"):
        raise ConfigError(
            "bias_feedforward needs an observer's bias: set the scenario's navigation.observer to passive or ekf",
            file=controller.source,
            key="bias_feedforward",
        )
    if controller.reference_model is not None and not controller.reference_model.stable_step(1.0 / control_rate):
        raise ConfigError(
            f"omega = {controller.reference_model.omega} rad/s is too fast for this scenario's control_rate "
            f"{control_rate} Hz: lower omega",
            file=controller.source,
            key="reference_model.omega",
        )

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
    unsupported = detection_unsupported(vehicle, wind is not None and wind.speed > 0.0, feedback.present)
    if fault_detection and unsupported:
        raise root.error("fault_detection", unsupported)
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
        degrees={
            "current.direction_deg": direction_deg,
            "initial.psi_deg": psi_deg,
            "wind.direction_deg": wind_deg,
            "waves.direction_deg": None if sea is None else sea[1],
        },
        wind=wind,
        waves=None if sea is None else sea[0],
        navigation=navigation,
        sensor_faults=faults_of_sensors,
        open_loop=open_loop,
        setpoints=tuple(setpoints),
        faults=tuple(f for f, _ in sorted(faults, key=lambda fi: fi[0].t)),
        vehicle=vehicle,
        controller=controller,
        source=str(path),
        feedback=feedback,
        fault_detection=fault_detection,
        geofence=geofence,
    )


def _geofence(root: Section, setpoints: list[Setpoint]) -> Geofence | None:
    """``geofence: {vertices_ne: [[n, e], ...]}``; the scenario's own set-points must lie inside it."""
    root.seen.add("geofence")
    if "geofence" not in root.data:
        return None
    section = root.section("geofence")
    raw = section.raw("vertices_ne")
    section.done()
    if not isinstance(raw, list) or not all(
        isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
        for v in raw
    ):
        raise section.error("vertices_ne", f"must be a list of [n, e] pairs of numbers (m), got {raw!r}")
    try:
        fence = Geofence(tuple((float(n), float(e)) for n, e in raw))
    except ConfigError as exc:
        raise section.error("vertices_ne", exc.reason) from None
    for i, sp in enumerate(setpoints):
        reason = fence.reason_outside(sp.eta[0], sp.eta[1])
        if reason is not None:
            raise root.error(f"setpoints[{i}]", f"the scenario's own set-point is {reason}")
    return fence


def _fault(item: Section, t: float, thruster: str, index: int) -> Fault:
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


def _relative(scenario: Path, value: Any, default: Path, root: Section, key: str) -> Path:
    if value is None:
        return default
    if not isinstance(value, str) or not value:
        raise root.error(key, f"must be a path, got {value!r}")
    resolved = (scenario.parent / value).resolve()
    if not resolved.is_file():
        raise root.error(key, f"file {resolved} does not exist")
    return resolved


def _check_faults(faults: list[tuple[Fault, Section]], vehicle: VehicleConfig) -> None:
    """Refuse a fault schedule that ever leaves the working or the accommodated set under-actuated."""
    allocator = vehicle.configurations()
    working = [True] * len(vehicle.thrusters)
    accommodated = [True] * len(vehicle.thrusters)
    for fault, item in sorted(faults, key=lambda fi: fi[0].t):
        azimuth = vehicle.thrusters.thrusters[fault.index].azimuth
        if fault.kind == "stuck" and azimuth:
            raise item.error(
                "kind", "a stuck fault is not modelled for an azimuth thruster (failed, degraded and stuck_angle are)"
            )
        if fault.kind == "stuck_angle" and not azimuth:
            raise item.error("kind", f"stuck_angle is a fault of an azimuth thruster; {fault.thruster} is fixed")
        # A stuck thruster no longer follows its command: it is lost for control like a failed one.
        working[fault.index] = not fault.removes_column
        if fault.accommodate:
            accommodated[fault.index] = not fault.removes_column
        for mask, what in ((working, "this fault"), (accommodated, "accommodating this fault")):
            try:
                allocator.configuration_for(mask)
            except UnderactuatedError as exc:
                raise item.error("thruster", f"{what} leaves the vehicle under-actuated: {exc}") from None
