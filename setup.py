"""ament_python package `skid_monitor`; the Python dependencies are declared here once."""

import sys
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "skid_monitor"

# What the core and the offline tools need (on a ROS machine these come from rosdep, see package.xml;
# each has a rosdep key there). What rosdep has no key for is an extra below, never a requirement.
REQUIRES = [
    "numpy>=1.24",
    "filterpy>=1.4.5",
    "scipy>=1.10",  # filterpy needs it too; the package imports it in sim.multibody
    "PyYAML>=6.0",
    "python-can>=4.3",
    "cantools>=39",
    "rosbags>=0.10",
    "matplotlib>=3.7",
    "tqdm>=4.60",
    "numba>=0.59",  # estimator.backend: compiled (imported only then)
]

EXTRAS = {
    # ROS 2 Kilted from PyPI wheels, for machines without a sourced ROS distro.
    "ros": [
        "ros-rclpy[fastrtps]",
        "ros-rcl-interfaces",
        "ros-builtin-interfaces",
        "ros-std-msgs",
        "ros-std-srvs",
        "ros-lifecycle-msgs",  # the managed node (ros.lifecycle_node); rclpy's lifecycle module imports it
        "ros-sensor-msgs",
        "ros-diagnostic-msgs",
        "ros-geometry-msgs",
        "ros-nav-msgs",
        "ros-rosgraph-msgs",
        "ros-ament-index-python",
    ],
    # The DBC files of the shipped CAN profiles (toyota, bmw_e9x): PyPI only, no rosdep key. Without
    # it a profile says to install it or to give the DBC file (--dbc FILE, parameter can.dbc).
    "opendbc": ["opendbc>=0.2"],
    # Truth simulator for `skid-monitor scenarios` and the tests.
    "sim": ["commonroad-vehicle-models>=3.0", "scipy>=1.10"],  # scipy: solve_ivp of the multi-body simulator
    # Optional CAN log format (.mf4).
    "mf4": ["asammdf>=7"],
    # `skid-monitor fleet`: drives scheduled on Dask, the results a Parquet dataset (DuckDB queries it);
    # bokeh serves Dask's dashboard (the tests do without it).
    "fleet": ["dask>=2024.1", "distributed>=2024.1", "pyarrow>=14", "duckdb>=0.10", "fsspec>=2023.1", "bokeh>=3.1"],
    # `skid-monitor bench` from a checkout (benchmarks/ is not installed): the root-finding reference.
    "bench": ["scipy>=1.10"],
    "test": [
        "pytest>=7",
        "pytest-xdist>=3",  # pytest -n N; the fixtures keep workers and parallel runs apart
        "hypothesis>=6",
        "ruff>=0.4",
        "mypy>=1.10",
        "types-PyYAML",
        "scipy>=1.10",
        "psutil>=5",
        # colcon build of the tests' `colcon_install` fixture (rosdep: python3-colcon-common-extensions)
        "colcon-core",
        "colcon-ros",
        "colcon-python-setup-py",
        "opendbc>=0.2",
        "asammdf>=7",
        "commonroad-vehicle-models>=3.0",
        "dask>=2024.1",
        "distributed>=2024.1",
        "pyarrow>=14",
        "duckdb>=0.10",
        "fsspec>=2023.1",
    ],
}

# ROS 2 Jazzy from PyPI wheels: what `./run test` installs into its second venv (.venv-jazzy, beside
# the project with --no-deps, REQUIRES and the sim and test extras) for the ROS tests on Jazzy. Not an
# extra, so that no install mixes it with the `ros` extra's Kilted wheels.
ROS_JAZZY = [
    "ros-rclpy[fastrtps]==7.1.6",
    "ros-jazzy-rcl-interfaces",
    "ros-jazzy-builtin-interfaces",
    "ros-jazzy-std-msgs",
    "ros-jazzy-std-srvs",
    "ros-jazzy-sensor-msgs",
    "ros-jazzy-diagnostic-msgs",
    "ros-jazzy-geometry-msgs",
    "ros-jazzy-nav-msgs",
    "ros-jazzy-rosgraph-msgs",
    "ros-jazzy-lifecycle-msgs",
    "ros-jazzy-ament-index-python",
]

# `ros2 run skid_monitor node` needs an executable named `node` in lib/skid_monitor (colcon's
# `setup.py install|develop`, redirected by setup.cfg). A pip install would put it into the venv's
# bin/ and shadow Node.js, so pip gets `skid-monitor-node` only. The managed node likewise:
# `lifecycle_node` (colcon), `skid-monitor-lifecycle-node` (pip).
COLCON_LAYOUT = any(cmd in ("install", "develop") for cmd in sys.argv[1:])
SCRIPTS = ["skid-monitor = skid_monitor.cli:main", "skid-monitor-node = skid_monitor.ros.node:main",
           "skid-monitor-lifecycle-node = skid_monitor.ros.lifecycle_node:main"]
if COLCON_LAYOUT:
    SCRIPTS += ["node = skid_monitor.ros.node:main", "lifecycle_node = skid_monitor.ros.lifecycle_node:main"]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    package_data={PACKAGE: ["data/*", "data/msgs/*/NOTICE", "data/msgs/*/msg/*.msg", "config/*.yaml",
                           "can/profiles/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.json")),  # + the Foxglove layout
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.xml")),
        # the sample drive, for `ros2 bag play --clock` (README, "ROS 2"), and its parameter file
        (f"share/{PACKAGE}/data", [f"{PACKAGE}/data/sample_drive.mcap", f"{PACKAGE}/data/sample_drive.yaml"]),
    ],
    python_requires=">=3.10",
    install_requires=REQUIRES,
    extras_require=EXTRAS,
    zip_safe=True,
    maintainer="skid_monitor developers",
    maintainer_email="skid-monitor@example.com",
    description="Onboard skid monitor for rear-drive vehicles (Klets eq. 23) as a ROS 2 package",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={"console_scripts": SCRIPTS},
)
