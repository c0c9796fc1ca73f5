"""colcon (ament_python) build of dp_sim; the repository's pyproject.toml is the pip route."""

from setuptools import setup

setup(
    name="dp_sim",
    version="0.1.0",
    packages=["dp_sim"],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/dp_sim"]),
        ("share/dp_sim", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="DP control developers",
    maintainer_email="dev@dp-control.example.org",
    description="The simulated vessel: the vehicle simulator node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "vehicle_sim = dp_sim.vehicle_sim:main",
        ]
    },
)
