"""colcon (ament_python) build of dp_graph; the repository's pyproject.toml is the pip route."""

from setuptools import setup

setup(
    name="dp_graph",
    version="0.1.0",
    packages=["dp_graph"],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/dp_graph"]),
        ("share/dp_graph", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="DP control developers",
    maintainer_email="dev@dp-control.example.org",
    description="The DP node graph's contract: names, QoS, conversions, node plumbing, diagnostics.",
    license="Apache-2.0",
)
