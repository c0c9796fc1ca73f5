"""colcon (ament_python) build of dp_core; the repository's pyproject.toml is the pip route."""

from glob import glob

from setuptools import setup

setup(
    name="dp_core",
    version="0.1.0",
    packages=["dp_core", "dp_core.allocation", "dp_core.capability", "dp_core.config"],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/dp_core"]),
        ("share/dp_core", ["package.xml"]),
        # Every vehicle, controller and node file (dp_core.config finds them here via the ament index),
        # and every scenario beside them (they name their vehicle as ../vehicle.yaml).
        ("share/dp_core/config", sorted(glob("../config/*.yaml") + glob("../config/*.xml"))),
        ("share/dp_core/config/scenarios", sorted(glob("../config/scenarios/*.yaml"))),
        ("share/dp_core/config/vessels", sorted(glob("../config/vessels/*.yaml"))),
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
