"""colcon (ament_python) build of dp_control; the repository's pyproject.toml is the pip route."""

from setuptools import setup

setup(
    name="dp_control",
    version="0.1.0",
    packages=["dp_control"],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/dp_control"]),
        ("share/dp_control", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="DP control developers",
    maintainer_email="dev@dp-control.example.org",
    description="Motion controller, allocator with alpha scaling, navigation and fault manager nodes.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "navigation = dp_control.navigation:main",
            "motion_controller = dp_control.motion_controller:main",
            "allocator = dp_control.allocator:main",
            "fault_manager = dp_control.fault_manager:main",
            "fault_detector = dp_control.fault_detector:main",
            "dp-fault = dp_control.cli:fault_main",
            "dp-setpoint = dp_control.cli:setpoint_main",
        ]
    },
)
