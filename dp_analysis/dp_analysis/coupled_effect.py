"""How much Fossen's ``M nu_c_dot`` term changes a run: the paper's model against its dp_3dof twin.

The paper's eq. (5) is the coupled DP model (:mod:`dp_core.coupled`) without
the ``M nu_c_dot`` term. Written as ``model.kind: dp_3dof`` with the paper's
diagonal ``m`` and ``d`` and nothing else, the vehicle differs from the
paper's only by that term, and only while it turns in a current.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dp_core.config import load_scenario
from dp_core.coupled import DPModel
from dp_core.metrics import summary
from dp_core.simulation import simulate


@dataclass(frozen=True)
class CurrentTermEffect:
    """The two runs' IAE (m s, m s, rad s) and how far apart they came (m, rad)."""

    scenario: str
    iae_first_order: tuple[float, float, float]
    iae_dp_3dof: tuple[float, float, float]
    max_position_difference: float
    max_heading_difference: float
    final_position_difference: float


def current_term_effect(path: Path) -> CurrentTermEffect:
    """Run the scenario at ``path`` (a first-order vehicle) as it is and with its dp_3dof twin."""
    scenario = load_scenario(path)
    twin = dataclasses.replace(
        scenario, vehicle=dataclasses.replace(scenario.vehicle, model=DPModel.from_first_order(scenario.vehicle.model))
    )
    a, b = simulate(scenario), simulate(twin)
    iae = [summary(r)["iae"] for r in (a, b)]
    gap = np.hypot(a.eta[:, 0] - b.eta[:, 0], a.eta[:, 1] - b.eta[:, 1])
    return CurrentTermEffect(
        scenario.name,
        tuple(iae[0][k] for k in ("n", "e", "psi")),
        tuple(iae[1][k] for k in ("n", "e", "psi")),
        float(gap.max()),
        float(np.abs(a.eta[:, 2] - b.eta[:, 2]).max()),
        float(gap[-1]),
    )


def markdown(effect: CurrentTermEffect) -> str:
    """The comparison as a table for the docs (ψ in degrees)."""
    rows = [
        ("paper's eq. (5), `first_order`", effect.iae_first_order),
        ("with `M ν̇_c`, `dp_3dof`", effect.iae_dp_3dof),
    ]
    lines = [
        f"Scenario `{effect.scenario}`, simulated in process with each model:",
        "",
        "| model | IAE n (m s) | IAE e (m s) | IAE ψ (deg s) |",
        "|---|---|---|---|",
    ]
    for label, (n, e, psi) in rows:
        lines.append(f"| {label} | {n:.2f} | {e:.2f} | {math.degrees(psi):.2f} |")
    lines += [
        "",
        f"The two trajectories come at most {effect.max_position_difference:.3f} m and "
        f"{math.degrees(effect.max_heading_difference):.3f}° apart, and end "
        f"{effect.final_position_difference:.2g} m apart.",
        "",
    ]
    return "\n".join(lines)
