#!/usr/bin/env python3
"""Write the committed figures of README.md and docs/ into ``docs/img/``.

    tools/doc_figures.py            (make docs-figures)

Each figure is drawn by ``dp_analysis.plots`` from the in-process reference
simulation (``dp_core.simulation.simulate``, no ROS) of a scenario file of
``config/scenarios/``: the node graph reproduces that simulation to 1e-9 (a
test checks it), so these are the figures ``make run`` draws from its bags.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "img"

# (scenario file, plotter, output name)
FIGURES = [
    ("paper-1-nominal-aw.yaml", "plot_positions", "paper-1-positions.png"),
    ("paper-3-fault-aw.yaml", "plot_alpha", "paper-3-alpha.png"),
]


def main() -> int:
    import matplotlib

    matplotlib.use("Agg")
    from dp_analysis import plots
    from dp_core.config import load_scenario
    from dp_core.simulation import simulate

    OUT.mkdir(parents=True, exist_ok=True)
    for scenario_file, plotter, name in FIGURES:
        scenario = load_scenario(ROOT / "config" / "scenarios" / scenario_file)
        run = simulate(scenario)
        what = {"plot_positions": "positions, demanded and actual", "plot_alpha": "scaling factor α"}[plotter]
        path = getattr(plots, plotter)(run, OUT / name, f"{scenario.name}: {what} (reference simulation)")
        print(f"doc_figures: wrote {Path(path).relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
