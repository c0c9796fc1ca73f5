"""colcon (ament_python) build of dp_core; the repository's pyproject.toml is the pip route."""

from setuptools import setup

setup(
    name="dp_core",
    version="0.1.0",
    packages=["dp_core", "dp_core.allocation"],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/dp_core"]),
        ("share/dp_core", ["package.xml"]),
        # The default vehicle and controller files (dp_core.config finds them here via the ament index).
        (
            "share/dp_core/config",
            [
                "../config/vehicle.yaml",
                "../config/controller.yaml",
                "../config/controller_auto.yaml",
                "../config/nodes.yaml",
            ],
        ),
        # The paper's scenarios (dp-paper's default), beside the files they name as ../vehicle.yaml.
        (
            "share/dp_core/config/scenarios",
            [
                f"../config/scenarios/paper-{k}.yaml"
                for k in ("1-nominal-aw", "2-nominal-no-aw", "3-fault-aw", "4-fault-no-aw")
            ],
        ),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="DP control developers",
    maintainer_email="dev@dp-control.example.org",
    description="Numpy-only core of constrained dynamic positioning: model, allocation, alpha scaling, controller, tuning, reference simulation.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "dp-tune = dp_core.cli:tune_main",
            "dp-reference = dp_core.cli:reference_main",
        ]
    },
)
