"""The graph's names, written once: nodes, topics, services, their types and who connects to whom.

Pure Python: no rclpy and no message package, so that the offline tools
(:mod:`dp_analysis`) read bags by these names without ROS. QoS profiles, time
stamps and message conversions are in :mod:`dp_graph.contract`.

Names are **relative**: a node resolves them in its namespace, so with no
namespace ``dp/tau_uc`` is ``/dp/tau_uc``, and under ``-r __ns:=/vessel2`` it
is ``/vessel2/dp/tau_uc``. Only ``/clock`` is global (the lock-step simulator
owns a domain's clock). :func:`resolve` gives the fully qualified name for a
namespace without a node; :func:`canonical` takes a recorded name back to its
un-namespaced form. Types are named as strings, since the message package may
be absent where bags are read (the bag reader decodes from embedded
definitions).
"""

from __future__ import annotations

WORLD_FRAME = "ned"
BODY_FRAME = "base_link"

# ---------------------------------------------------------------- node names

NODE_SIM = "vehicle_sim"
NODE_NAVIGATION = "navigation"
NODE_CONTROLLER = "motion_controller"
NODE_ALLOCATOR = "allocator"
NODE_FAULT_MANAGER = "fault_manager"
NODE_RECORDER = "recorder"
NODE_VISUALIZER = "visualizer"
NODE_RUNNER = "dp_run"
NODE_DETECTOR = "fault_detector"

# ---------------------------------------------------------------- topic and service names

CLOCK = "/clock"  # global: the lock-step simulator owns its domain's clock
TOPIC_SIM_ODOM = "dp/sim/odom"
TOPIC_SIM_FORCE = "dp/sim/thruster_force"
TOPIC_SIM_HEALTH = "dp/sim/thruster_failure"
TOPIC_NAV_ODOM = "dp/nav/odom"
TOPIC_SETPOINT = "dp/setpoint"
TOPIC_SETPOINT_ACTIVE = "dp/controller/setpoint"
#: dp_interfaces/SetpointResult: the controller's answer to every set-point, taken or refused, with the reason.
TOPIC_SETPOINT_RESULT = "dp/controller/setpoint_result"
TOPIC_CONTROLLER_STATUS = "dp/controller/status"
TOPIC_TAU_UC = "dp/tau_uc"
TOPIC_TAU_D = "dp/tau_d"
TOPIC_THRUSTER_CMD = "dp/thruster_cmd"
TOPIC_ALLOCATION = "dp/allocation"
TOPIC_HEALTH = "dp/thruster_health"
TOPIC_RECORDER_STATUS = "dp/recorder/status"
#: dp_interfaces/FaultDetectorStatus, one per step: only in runs with fault detection.
TOPIC_FDI_STATUS = "dp/fault_detector/status"
#: diagnostic_msgs/DiagnosticArray from every node, 1 Hz of the clock the node uses.
TOPIC_DIAGNOSTICS = "diagnostics"
#: visualization_msgs/MarkerArray in the world frame (the visualizer node).
TOPIC_VISUALIZATION = "visualization"
#: At sea (the simulator has waves): the wave-frequency motion xi (nav_msgs/Odometry: pose xi in
#: NED, twist its rate, NED too) and the wave drift on the low-frequency model (body frame).
TOPIC_SIM_WAVE_MOTION = "dp/sim/wave_motion"
TOPIC_SIM_WAVE_DRIFT = "dp/sim/wave_drift"
#: With ``navigation:``: each sensor's geometry_msgs/PoseWithCovarianceStamped (:func:`sensor_topic`),
#: the simulator's per-step list of them (lock-step plumbing), and navigation's bias and wave motion.
SENSOR_PREFIX = "dp/sensors/"
TOPIC_SENSOR_SYNC = "dp/sim/sensor_sync"
TOPIC_NAV_BIAS = "dp/nav/bias"
TOPIC_NAV_WAVE = "dp/nav/wave"
SRV_FAULT = "dp/fault_manager/set_thruster_fault"
SRV_SIM_FAILURE = "dp/sim/set_thruster_failure"
SRV_RUN_UNTIL = "dp/sim/run_until"
SRV_ALLOCATOR_CONFIG = "dp/allocator/set_config"
#: dp_interfaces/action/GoTo, served by the motion controller: a set-point with feedback until reached.
ACTION_GOTO = "dp/goto"

#: Every recorded topic of the graph with its type (what ``dp-run`` records).
TOPICS = {
    CLOCK: "rosgraph_msgs/msg/Clock",
    TOPIC_SIM_ODOM: "nav_msgs/msg/Odometry",
    TOPIC_SIM_FORCE: "dp_interfaces/msg/ThrusterCommand",
    TOPIC_SIM_HEALTH: "dp_interfaces/msg/ThrusterHealth",
    TOPIC_NAV_ODOM: "nav_msgs/msg/Odometry",
    TOPIC_SETPOINT: "geometry_msgs/msg/PoseStamped",
    TOPIC_SETPOINT_ACTIVE: "geometry_msgs/msg/PoseStamped",
    TOPIC_SETPOINT_RESULT: "dp_interfaces/msg/SetpointResult",
    TOPIC_CONTROLLER_STATUS: "dp_interfaces/msg/ControllerStatus",
    TOPIC_TAU_UC: "geometry_msgs/msg/WrenchStamped",
    TOPIC_TAU_D: "geometry_msgs/msg/WrenchStamped",
    TOPIC_THRUSTER_CMD: "dp_interfaces/msg/ThrusterCommand",
    TOPIC_ALLOCATION: "dp_interfaces/msg/AllocationStatus",
    TOPIC_HEALTH: "dp_interfaces/msg/ThrusterHealth",
    TOPIC_DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    TOPIC_VISUALIZATION: "visualization_msgs/msg/MarkerArray",
}

#: Recorded only when the run has fault detection (``fault_detection: true``): a
#: run without a detector must not list a topic nobody publishes.
DETECTOR_TOPICS = {TOPIC_FDI_STATUS: "dp_interfaces/msg/FaultDetectorStatus"}


#: Recorded only at sea (``waves:``): the truth of the sea, for analysis.
SEA_TOPICS = {
    TOPIC_SIM_WAVE_MOTION: "nav_msgs/msg/Odometry",
    TOPIC_SIM_WAVE_DRIFT: "geometry_msgs/msg/WrenchStamped",
}


def sensor_topic(name: str) -> str:
    """The topic of the sensor ``name``: ``dp/sensors/<name>``."""
    return SENSOR_PREFIX + name


def navigation_topics(sensors) -> dict[str, str]:
    """With ``navigation:``: the topics of the sensors named, the lock-step list, and navigation's outputs."""
    out = {sensor_topic(name): "geometry_msgs/msg/PoseWithCovarianceStamped" for name in sensors}
    out[TOPIC_SENSOR_SYNC] = "dp_interfaces/msg/SensorSync"
    out[TOPIC_NAV_BIAS] = "geometry_msgs/msg/WrenchStamped"
    out[TOPIC_NAV_WAVE] = "geometry_msgs/msg/PoseStamped"
    return out


def topics_for(fault_detection: bool, at_sea: bool = False, sensors=None) -> dict[str, str]:
    """The topics a run records: :data:`TOPICS`, plus the detector's when it runs, the sea's at sea,
    and navigation's when it navigates by ``sensors`` (their names; None: it passes the truth through)."""
    out = dict(TOPICS)
    if fault_detection:
        out |= DETECTOR_TOPICS
    if at_sea:
        out |= SEA_TOPICS
    if sensors is not None:
        out |= navigation_topics(sensors)
    return out


#: Topics with exactly one message per control step in a lock-step run
#: (``/clock`` and the odometry carry one more: the final state).
PER_STEP_TOPICS = (
    TOPIC_SIM_FORCE,
    TOPIC_CONTROLLER_STATUS,
    TOPIC_TAU_UC,
    TOPIC_TAU_D,
    TOPIC_THRUSTER_CMD,
    TOPIC_ALLOCATION,
)
PER_STATE_TOPICS = (CLOCK, TOPIC_SIM_ODOM, TOPIC_NAV_ODOM)
#: Topics that outside tools may publish volatile (a user's set-point).
VOLATILE_TOPICS = (TOPIC_SETPOINT,)
#: Topics recorded only once a publisher appears (markers: no visualizer in lock-step by default).
ON_DEMAND_TOPICS = (TOPIC_VISUALIZATION,)

#: topic -> (publishing node, subscribing nodes): what ``dp-run`` waits to see matched.
CONNECTIONS = {
    CLOCK: (NODE_SIM, [NODE_RECORDER]),
    TOPIC_SIM_ODOM: (NODE_SIM, [NODE_NAVIGATION, NODE_RECORDER]),
    TOPIC_SIM_FORCE: (NODE_SIM, [NODE_RECORDER]),
    TOPIC_SIM_HEALTH: (NODE_SIM, [NODE_RECORDER]),
    TOPIC_NAV_ODOM: (NODE_NAVIGATION, [NODE_CONTROLLER, NODE_RECORDER]),
    TOPIC_TAU_UC: (NODE_CONTROLLER, [NODE_ALLOCATOR, NODE_RECORDER]),
    TOPIC_CONTROLLER_STATUS: (NODE_CONTROLLER, [NODE_RECORDER]),
    TOPIC_SETPOINT_ACTIVE: (NODE_CONTROLLER, [NODE_RECORDER, NODE_RUNNER]),
    TOPIC_SETPOINT_RESULT: (NODE_CONTROLLER, [NODE_RECORDER]),
    TOPIC_TAU_D: (NODE_ALLOCATOR, [NODE_CONTROLLER, NODE_RECORDER]),
    TOPIC_THRUSTER_CMD: (NODE_ALLOCATOR, [NODE_SIM, NODE_RECORDER]),
    TOPIC_ALLOCATION: (NODE_ALLOCATOR, [NODE_RECORDER]),
    TOPIC_HEALTH: (NODE_FAULT_MANAGER, [NODE_RECORDER]),
    TOPIC_SETPOINT: (NODE_RUNNER, [NODE_CONTROLLER, NODE_RECORDER]),
}

#: What ``dp-run`` also waits for when the run has a fault detector.
DETECTOR_CONNECTIONS = {
    TOPIC_FDI_STATUS: (NODE_DETECTOR, [NODE_SIM, NODE_RECORDER]),
    TOPIC_THRUSTER_CMD: (NODE_ALLOCATOR, [NODE_DETECTOR]),
    TOPIC_SIM_FORCE: (NODE_SIM, [NODE_DETECTOR]),
    TOPIC_NAV_ODOM: (NODE_NAVIGATION, [NODE_DETECTOR]),
    TOPIC_HEALTH: (NODE_FAULT_MANAGER, [NODE_DETECTOR]),
}

#: What ``dp-run`` also waits for at sea.
SEA_CONNECTIONS = {
    TOPIC_SIM_WAVE_MOTION: (NODE_SIM, [NODE_RECORDER]),
    TOPIC_SIM_WAVE_DRIFT: (NODE_SIM, [NODE_RECORDER]),
}

#: service -> the node that serves it.
SERVICES = {
    SRV_SIM_FAILURE: NODE_SIM,
    SRV_RUN_UNTIL: NODE_SIM,
    SRV_FAULT: NODE_FAULT_MANAGER,
    SRV_ALLOCATOR_CONFIG: NODE_ALLOCATOR,
}


def namespace_of(value: str | None) -> str:
    """A namespace as ROS spells it: ``''`` (none) or ``'/a/b'``; ``vessel1``, ``/vessel1/`` -> ``/vessel1``.

    Raises ValueError naming the rule a bad namespace breaks.
    """
    if value is None:
        return ""
    ns = "/" + value.strip().strip("/")
    if ns == "/":
        return ""
    for part in ns[1:].split("/"):
        if (
            not part
            or not part.isascii()
            or not (part[0].isalpha() or part[0] == "_")
            or not all(c.isalnum() or c == "_" for c in part)
        ):
            raise ValueError(
                f"namespace {value!r} is not a valid ROS namespace: tokens of letters, digits and '_', "
                "not starting with a digit, separated by '/'"
            )
    return ns


def resolve(name: str, namespace: str = "") -> str:
    """The fully qualified name of a contract name under ``namespace`` (absolute names stay as they are)."""
    if name.startswith("/"):
        return name
    return f"{namespace_of(namespace)}/{name}"


def canonical(resolved: str, namespace: str) -> str:
    """A recorded (resolved) name back to its un-namespaced form: ``/vessel1/dp/tau_uc`` -> ``/dp/tau_uc``."""
    ns = namespace_of(namespace)
    if ns and resolved.startswith(ns + "/"):
        return resolved[len(ns) :]
    return resolved


def namespace_of_topics(topics) -> str:
    """The namespace a set of recorded topic names was resolved in, from where ``dp/sim/odom`` sits.

    ``''`` when it sits at the root or is absent (then names are taken as they are).
    """
    suffix = "/" + TOPIC_SIM_ODOM
    for topic in topics:
        if topic.endswith(suffix):
            return topic[: -len(suffix)]
    for name in (TOPIC_ALLOCATION, TOPIC_CONTROLLER_STATUS, TOPIC_SIM_FORCE):
        for topic in topics:
            if topic.endswith("/" + name):
                return topic[: -len(name) - 1]
    return ""
