"""colcon (ament_python) build of dp_bringup; the repository's pyproject.toml is the pip route."""

from setuptools import setup

setup(
    name="dp_bringup",
    version="0.1.0",
    packages=["dp_bringup"],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/dp_bringup"]),
        ("share/dp_bringup", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="DP control developers",
    maintainer_email="dev@dp-control.example.org",
    description="Starting and supervising a DP graph: dp-run, warm spares, the recorder, dp-status, the marker visualizer and dp-replay --republish.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "recorder = dp_bringup.recorder:main",
            "visualizer = dp_bringup.visualizer:main",
            "dp-status = dp_bringup.status:main",
            "dp-run = dp_bringup.run:main",
            "dp-replay = dp_bringup.republish:main",
        ]
    },
)
