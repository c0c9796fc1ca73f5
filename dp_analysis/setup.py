"""colcon (ament_python) build of dp_analysis; the repository's pyproject.toml is the pip route."""

from setuptools import setup

setup(
    name="dp_analysis",
    version="0.1.0",
    packages=["dp_analysis"],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/dp_analysis"]),
        ("share/dp_analysis", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="DP control developers",
    maintainer_email="dev@dp-control.example.org",
    description="Offline analysis without ROS: bag reading, metrics, replay, plots, animation, and the experiments and their reports.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "dp-paper = dp_analysis.paper:main",
            "dp-identify = dp_analysis.identify:main",
            "dp-capability = dp_analysis.capability:main",
        ]
    },
)
