"""colcon (ament_python) build of dp_console; the repository's pyproject.toml is the pip route."""

from setuptools import setup

setup(
    name="dp_console",
    version="0.1.0",
    packages=["dp_console"],
    package_data={"dp_console": ["static/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/dp_console"]),
        ("share/dp_console", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="DP control developers",
    maintainer_email="dev@dp-control.example.org",
    description="The DP operator console: a web page (HTTP and WebSocket) on a live graph or a bag.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["dp-console = dp_console.cli:main"]},
)
