"""What a run starts: the graph's node processes, what must be matched, and every node's parameters.

Pure data from the scenario (no ROS): :mod:`dp_bringup.run` writes the
parameters file and starts the processes; ``bench/`` builds the same graph
from these.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import yaml

from dp_core.config import Scenario
from dp_core.errors import ConfigError
from dp_core.fdi_params import DetectorParams
from dp_graph import names

#: name -> module of every process of the graph, in start order. The
#: controller side is dp_control's: dp-run launches it (an exec dependency,
#: as a bringup package has), it imports nothing from it.
NODES = {
    names.NODE_RECORDER: "dp_bringup.recorder",
    names.NODE_SIM: "dp_sim.vehicle_sim",
    names.NODE_NAVIGATION: "dp_control.navigation",
    names.NODE_CONTROLLER: "dp_control.motion_controller",
    names.NODE_ALLOCATOR: "dp_control.allocator",
    names.NODE_FAULT_MANAGER: "dp_control.fault_manager",
}
#: Started only when the scenario says ``fault_detection: true``.
DETECTOR = (names.NODE_DETECTOR, "dp_control.fault_detector")


#: Started only when markers are asked for (``--viz-rate``; real time by default).
VISUALIZER = (names.NODE_VISUALIZER, "dp_bringup.visualizer")
#: ``--nodes``: every name it accepts.
NODE_NAMES = (*NODES, DETECTOR[0], VISUALIZER[0])
#: Markers per second in real time unless --viz-rate says otherwise; lock-step: none.
DEFAULT_VIZ_RATE = 5.0


def nodes_for(scenario: Scenario) -> dict:
    return NODES | ({DETECTOR[0]: DETECTOR[1]} if scenario.fault_detection else {})


def modules_for(scenario: Scenario, viz_rate: float, local_nodes: frozenset[str] | None) -> dict:
    """name -> module of the processes this host starts: the graph (with markers if any), cut to ``--nodes``."""
    nodes = nodes_for(scenario)
    if viz_rate > 0:
        nodes[VISUALIZER[0]] = VISUALIZER[1]
    if local_nodes is not None:
        nodes = {name: module for name, module in nodes.items() if name in local_nodes}
    return nodes


def connections_for(scenario: Scenario, realtime: bool = False) -> dict:
    """What dp-run waits to see matched: the contract's connections, and the detector's when it runs.

    In real time there is no ``/clock``, and the simulator does not listen to the
    detector's status (it gates only lock-step runs).
    """
    out = {t: (p, list(s)) for t, (p, s) in names.CONNECTIONS.items() if not (realtime and t == names.CLOCK)}
    if scenario.fault_detection:
        for topic, (pub, subs) in names.DETECTOR_CONNECTIONS.items():
            if realtime and topic == names.TOPIC_FDI_STATUS:
                subs = [s for s in subs if s != names.NODE_SIM]
            if topic in out:
                out[topic][1].extend(subs)
            else:
                out[topic] = (pub, list(subs))
    if scenario.waves is not None:
        out.update({t: (p, list(s)) for t, (p, s) in names.SEA_CONNECTIONS.items()})
    if scenario.navigation is not None:
        if scenario.navigation.observer != "passthrough":  # an observer reads the sensors, not the truth
            out[names.TOPIC_SIM_ODOM] = (names.NODE_SIM, [names.NODE_RECORDER])
        for sensor in scenario.vehicle.sensors:
            out[names.sensor_topic(sensor.name)] = (names.NODE_SIM, [names.NODE_NAVIGATION, names.NODE_RECORDER])
        # Lock-step plumbing: in real time navigation steps on its own timer and does not read it.
        readers = [names.NODE_RECORDER] if realtime else [names.NODE_NAVIGATION, names.NODE_RECORDER]
        out[names.TOPIC_SENSOR_SYNC] = (names.NODE_SIM, readers)
        out[names.TOPIC_NAV_BIAS] = (names.NODE_NAVIGATION, [names.NODE_RECORDER])
        out[names.TOPIC_NAV_WAVE] = (names.NODE_NAVIGATION, [names.NODE_RECORDER])
        if scenario.controller.bias_feedforward:
            out[names.TOPIC_NAV_BIAS][1].append(names.NODE_CONTROLLER)
    return out


def node_parameters(scenario: Scenario, bag: Path, realtime: bool, namespace: str = "", viz_rate: float = 0.0) -> dict:
    """The ROS parameters file of a run: everything the nodes need from the scenario.

    Keyed ``/**`` and ``/**/<node>``, so the file applies to the nodes in any namespace.
    """
    thrusters = scenario.vehicle.thrusters
    run_info = {
        "scenario": scenario.name,
        "source": scenario.source,
        "control_rate": scenario.control_rate,
        "duration": scenario.duration,
        "anti_windup": scenario.anti_windup,
        "allocation": scenario.vehicle.method,
        "names": list(thrusters.names),
        "lower": thrusters.L.tolist(),
        "upper": thrusters.U.tolist(),
        "B": thrusters.B.ravel().tolist(),
        "positions": [list(t.position) for t in thrusters.thrusters],
        "directions": [list(t.direction) for t in thrusters.thrusters],
        "setpoints": [{"t": s.t, "eta": list(s.eta)} for s in scenario.setpoints],
        "faults": [
            {
                "t": f.t,
                "thruster": f.thruster,
                "accommodate": f.accommodate,
                "failed": f.failed,
                "kind": f.kind,
                "force": f.force,
                "efficiency": f.efficiency,
            }
            for f in scenario.faults
        ],
        "fault_detection": scenario.fault_detection,
        "feedback": {
            "present": scenario.feedback.present,
            "noise_std": scenario.feedback.noise_std,
            "seed": scenario.feedback.seed,
        },
        "mode": "realtime" if realtime else "lockstep",
        "open_loop": scenario.open_loop is not None,
        "namespace": namespace,
        "current": {"speed": scenario.current.speed, "direction_deg": scenario.degrees["current.direction_deg"]},
        **({"geofence": [list(v) for v in scenario.geofence.vertices]} if scenario.geofence is not None else {}),
    }
    common = {
        "vehicle_file": str(scenario.vehicle.source),
        "control_rate": scenario.control_rate,
        "lockstep": not realtime,
    }
    current = {"speed": scenario.current.speed, "direction_deg": scenario.degrees["current.direction_deg"]}
    return {
        "/**": {"ros__parameters": common},
        "/**/vehicle_sim": {
            "ros__parameters": {
                "sim_substeps": scenario.sim_substeps,
                "current": dict(current),
                "initial": {
                    "n": scenario.initial[0],
                    "e": scenario.initial[1],
                    "psi_deg": scenario.degrees["initial.psi_deg"],
                },
                "duration": 0.0 if realtime else scenario.duration,
                "feedback": {
                    "present": "true" if scenario.feedback.present else "false",
                    "noise_std": scenario.feedback.noise_std,
                    "seed": scenario.feedback.seed,
                },
                "detector_gate": scenario.fault_detection and not realtime,
                "detector_delay": DetectorParams().delay_steps,
                **(
                    {"wind": {"speed": scenario.wind.speed, "direction_deg": scenario.degrees["wind.direction_deg"]}}
                    if scenario.wind is not None
                    else {}
                ),
                **({"waves": _waves(scenario)} if scenario.waves is not None else {}),
                **(_sensors(scenario) if scenario.navigation is not None else {}),
                "autostart": False,
            }
        },
        **({"/**/navigation": {"ros__parameters": _navigation(scenario)}} if scenario.navigation is not None else {}),
        "/**/fault_detector": {
            "ros__parameters": {"feedback_present": "true" if scenario.feedback.present else "false"}
        },
        "/**/motion_controller": {
            "ros__parameters": {
                "controller_file": str(scenario.controller.source),
                "stop_time": 0.0 if realtime else scenario.duration,
                **({"open_loop": scenario.open_loop.arrays()} if scenario.open_loop is not None else {}),
                **({"geofence": _geofence(scenario.geofence)} if scenario.geofence is not None else {}),
            }
        },
        "/**/allocator": {
            "ros__parameters": {
                "anti_windup": scenario.anti_windup,
                "method": scenario.vehicle.method,
                "rate_limits": _rate_limits(scenario.vehicle),
            }
        },
        "/**/recorder": {
            "ros__parameters": {
                "output": str(bag),
                "run_info": json.dumps(run_info),
                "fault_detection": scenario.fault_detection,
                "at_sea": scenario.waves is not None,
                **({"sensors": [x.name for x in scenario.vehicle.sensors]} if scenario.navigation is not None else {}),
            }
        },
        "/**/visualizer": {"ros__parameters": {"rate": float(viz_rate), "current": dict(current)}},
    }


def write_parameters(path: Path, data: dict, extra: dict) -> None:
    """The parameters file at ``path``: ``data`` (see :func:`node_parameters`) with ``extra`` (``--params``) over it."""
    for node, values in extra.items():
        data.setdefault(f"/**/{node}", {"ros__parameters": {}})["ros__parameters"].update(values)
    path.write_text(yaml.safe_dump(data, sort_keys=False))


def load_node_parameters(path: Path) -> dict[str, dict]:
    """``--params FILE``: ``{node name: {parameter: value}}`` for nodes of the graph.

    ConfigError names what is wrong.
    """
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: cannot read ({exc})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: must be a mapping of node name to parameters")
    for node, values in data.items():
        if node not in NODE_NAMES:
            raise ConfigError(f"{path}: key '{node}': not a node of the graph ({', '.join(NODE_NAMES)})")
        if not isinstance(values, dict) or not all(isinstance(k, str) for k in values):
            raise ConfigError(f"{path}: key '{node}': must be a mapping of parameter name to value")
    return data


def parse_nodes(value: str | None, realtime: bool, no_timeline: bool) -> frozenset[str] | None:
    """``--nodes`` as a set of node names (None: the whole graph here); ValueError names the flag and the fault."""
    if value is None:
        if no_timeline:
            raise ValueError("--no-timeline needs --nodes (a host running the whole graph plays its own timeline)")
        return None
    if not realtime:
        raise ValueError(
            "--nodes needs --realtime (a lock-step graph steps in one clock; it is not split across hosts)"
        )
    names = [n.strip() for n in value.split(",")]
    if not any(names):
        raise ValueError("--nodes: empty list; name at least one node")
    if "" in names:
        raise ValueError(f"--nodes: empty name in {value!r}")
    unknown = [n for n in names if n not in NODE_NAMES]
    if unknown:
        raise ValueError(f"--nodes: unknown node {', '.join(repr(n) for n in unknown)}; known: {', '.join(NODE_NAMES)}")
    return frozenset(names)


def _geofence(fence) -> dict:
    """The controller's ``geofence.n`` and ``geofence.e``: the vertices' coordinates (m)."""
    return {"n": [float(v[0]) for v in fence.vertices], "e": [float(v[1]) for v in fence.vertices]}


def _rate_limits(vehicle) -> str:
    """The allocator's ``rate_limits``: the scenario's choice for the azimuths' qp, else empty (the vehicle file's)."""
    if not vehicle.thrusters.azimuths:
        return ""
    return "true" if vehicle.qp.rate_limits else "false"


def _waves(scenario: Scenario) -> dict:
    """The simulator's ``waves.*`` parameters of the scenario's sea (the direction as the file gives it)."""
    sea = scenario.waves
    return {
        "hs": sea.hs,
        "tp": sea.tp,
        "gamma": sea.gamma,
        "direction_deg": scenario.degrees["waves.direction_deg"],
        "spreading": 0.0 if sea.spreading is None else sea.spreading,
        "seed": sea.seed,
        "components": sea.components,
        "omega_min": sea.omega_min,
        "omega_max": sea.omega_max,
    }


def _sensors(scenario: Scenario) -> dict:
    """The simulator publishes the vessel's sensors, with the scenario's timeline of their faults."""
    faults = [
        {"t": f.t, "sensor": f.sensor, "kind": f.kind, "offset_m": list(f.offset)} for f in scenario.sensor_faults
    ]
    return {"sensors": {"publish": True, "faults": json.dumps(faults)}}


def _navigation(scenario: Scenario) -> dict:
    """The navigation node's parameters: navigate by the sensors through the scenario's observer."""
    nav = scenario.navigation
    p, e = nav.passive, nav.ekf
    return {
        "sensors": True,
        "at_sea": scenario.waves is not None,
        "observer": nav.observer,
        "initial": {"n": scenario.initial[0], "e": scenario.initial[1], "psi_deg": scenario.degrees["initial.psi_deg"]},
        "reference_timeout": nav.reference_timeout,
        "dead_reckoning_error_s": nav.dead_reckoning_error_s,
        "gate": nav.gate,
        "prediction_std": nav.prediction_std,
        "heading_prediction_std_deg": math.degrees(nav.heading_prediction_std),
        "passive": {
            "omega0": p.omega0,
            "damping": p.damping,
            "notch": p.notch,
            "cutoff": p.cutoff,
            "bias_time_constant": p.bias_time_constant,
            "velocity_gain": list(p.velocity_gain),
            "bias_ratio": p.bias_ratio,
        },
        "ekf": {
            "omega0": e.omega0,
            "damping": e.damping,
            "bias_time_constant": e.bias_time_constant,
            "wave_noise": list(e.wave_noise),
            "bias_noise": list(e.bias_noise),
            "velocity_noise": list(e.velocity_noise),
            "initial_std": list(e.initial_std),
        },
    }
