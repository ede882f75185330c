"""Build script of the ament_python package ``ipmc_fin_ros``.

Works both ways the package is installed:

* ``colcon build`` on a full ROS 2 install (``setup.py develop``/``install``; ``setup.cfg`` puts the
  console scripts in ``lib/ipmc_fin_ros``);
* ``pip install .`` into a venv with the ``ros-kilted-*`` wheels. pip ignores ``setup.cfg``'s
  ``script_dir``/``install_scripts``, so every executable also ships as a small wrapper installed
  through ``data_files`` into ``lib/ipmc_fin_ros/``, where ``ros2 run`` looks for it.

The wrappers are added only when a wheel is built (pip, ``python -m build``): under colcon
(``setup.py install``/``develop``, and colcon's ``run_setup(--dry-run)`` introspection) the console
scripts already land in ``lib/ipmc_fin_ros`` and a wrapper of the same name would replace one or
the other depending on file times and build history. Nothing is then written to the source tree.
"""

from __future__ import annotations

import os
import stat
import sys
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "ipmc_fin_ros"
HERE = os.path.dirname(os.path.abspath(__file__))

# name -> "module:function"
EXECUTABLES = {
    # ROS nodes (one process each)
    "fin_plant": "ipmc_fin_ros.nodes.fin_plant:main",
    "fin_drive": "ipmc_fin_ros.nodes.fin_drive:main",
    "vehicle_dynamics": "ipmc_fin_ros.nodes.vehicle_dynamics:main",
    "sim_clock": "ipmc_fin_ros.nodes.sim_clock:main",
    "guidance": "ipmc_fin_ros.nodes.guidance:main",
    "fin_vehicle": "ipmc_fin_ros.nodes.composed:main",
    "fin_recorder": "ipmc_fin_ros.nodes.fin_recorder:main",
    # command-line tools
    "fin_sim": "ipmc_fin_ros.cli.fin_sim:main",
    "fin_replay": "ipmc_fin_ros.cli.fin_replay:main",
    "fin_analyze": "ipmc_fin_ros.cli.fin_analyze:main",
    "fin_design": "ipmc_fin_ros.cli.fin_design:main",
    "fin_figures": "ipmc_fin_ros.cli.fin_figures:main",
    "fin_sweep": "ipmc_fin_ros.cli.fin_sweep:main",
    "fin_bench": "ipmc_fin_ros.cli.fin_bench:main",
    "fin_thrust": "ipmc_fin_ros.cli.fin_thrust:main",
}

WRAPPER = """#!/bin/sh
# ros2 run entry point of {package} ({name}); installed by setup.py's data_files.
# Uses the Python of the prefix it is installed in (a venv) when there is one, else python3.
here=$(dirname "$(readlink -f "$0")")
prefix=$(dirname "$(dirname "$here")")
py="$prefix/bin/python3"
[ -x "$py" ] || py=python3
exec "$py" -c 'import sys; from {module} import {func}; sys.exit({func}())' "$@"
"""


def _write_wrappers() -> list[str]:
    out_dir = os.path.join(HERE, "build", "ros2_run_wrappers")
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for name, target in EXECUTABLES.items():
        module, func = target.split(":")
        path = os.path.join(out_dir, name)
        text = WRAPPER.format(package=PACKAGE, name=name, module=module, func=func)
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(path, os.stat(path).st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
        paths.append(os.path.relpath(path, HERE))
    return paths


def _tree(src: str, dest_root: str) -> list[tuple[str, list[str]]]:
    """Map every file under ``src`` to ``dest_root/<relative dir>`` for ``data_files``."""
    entries: dict[str, list[str]] = {}
    for path in sorted(glob(os.path.join(src, "**", "*"), recursive=True)):
        if os.path.isfile(path) and "__pycache__" not in path:
            rel_dir = os.path.relpath(os.path.dirname(path), src)
            dest = dest_root if rel_dir == "." else os.path.join(dest_root, rel_dir)
            entries.setdefault(dest, []).append(path)
    return sorted(entries.items())


data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
    ("share/" + PACKAGE, ["package.xml"]),
    ("share/" + PACKAGE + "/launch", sorted(glob("launch/*.launch.py"))),
]
if "bdist_wheel" in sys.argv[1:]:
    data_files.append(("lib/" + PACKAGE, _write_wrappers()))
data_files += _tree("config", "share/" + PACKAGE + "/config")

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "bench"]),
    data_files=data_files,
    python_requires=">=3.11",
    install_requires=[
        "numpy",
        "scipy",
        "numba",
        "PyYAML",
        "matplotlib",
        "control",
        "mcap",
        "mcap-ros2-support",
        "zstandard",
        "pyvisa",
        "pyvisa-py",
    ],
    extras_require={
        # pip-only ROS 2 (see requirements.txt for the pinned set the Makefile installs)
        "ros": [
            "ros-kilted-rclpy[fastrtps]",
            "ros-kilted-common-interfaces",
        ],
        "test": ["pytest"],
    },
    zip_safe=False,
    maintainer="ipmc_fin_ros developers",
    maintainer_email="ipmc-fin-ros@example.invalid",
    description="IPMC pectoral-fin vehicle: fin physics, resonance drive, vehicle dynamics, MCAP",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [f"{n} = {t}" for n, t in EXECUTABLES.items()],
    },
)
