"""ament_python packaging for marine_adaptive_control (built by colcon; see scripts/dev.sh)."""

import os
import re
import sys
from glob import glob

from setuptools import find_packages, setup

PACKAGE_NAME = "marine_adaptive_control"
HERE = os.path.dirname(os.path.abspath(__file__))

# One entry per line: 'command = module:function'. `ros2 run marine_adaptive_control <command>`
# runs <prefix>/lib/marine_adaptive_control/<command> (see setup.cfg).
CONSOLE_SCRIPTS = [
    "reproduce = marine_adaptive_control.cli.reproduce:main",
    "simulator = marine_adaptive_control.ros.nodes.simulator:main",
    "controller = marine_adaptive_control.ros.nodes.controller:main",
    "reference_publisher = marine_adaptive_control.ros.nodes.reference_publisher:main",
    "run_examples = marine_adaptive_control.cli.run_examples:main",
    "recorder = marine_adaptive_control.ros.nodes.recorder:main",
    "replay = marine_adaptive_control.ros.nodes.replay:main",
    "recover = marine_adaptive_control.cli.recover:main",
    "campaign = marine_adaptive_control.cli.campaign:main",
    "tune = marine_adaptive_control.cli.tune:main",
    "identify = marine_adaptive_control.cli.identify:main",
    "commission = marine_adaptive_control.cli.commission:main",
]


def read_version():
    """Return ``__version__`` from the package's ``__init__.py`` without importing it."""
    path = os.path.join(HERE, PACKAGE_NAME, "__init__.py")
    with open(path, encoding="utf-8") as f:
        text = f.read()
    match = re.search(r'^__version__\s*=\s*[\'"]([^\'"]+)[\'"]', text, re.MULTILINE)
    if match is None:
        raise RuntimeError(f'no __version__ = "..." line in {path}')
    return match.group(1)


def tree_data_files(source_dir, target_dir):
    """Map every file under ``source_dir`` (recursively) to the same relative place under ``target_dir``.

    Returns a list of ``(install_dir, [files])`` pairs for ``data_files``; empty when ``source_dir``
    is missing or holds no files. Hidden files and folders (``.gitkeep``, ``.cache``) are skipped.
    """
    pairs = []
    for dirpath, dirnames, filenames in os.walk(source_dir):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        files = sorted(
            os.path.join(dirpath, name) for name in filenames if not name.startswith(".")
        )
        if files:
            rel = os.path.relpath(dirpath, source_dir)
            dest = target_dir if rel == "." else os.path.join(target_dir, rel)
            pairs.append((dest, files))
    return pairs


SHARE = os.path.join("share", PACKAGE_NAME)

data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE_NAME]),
    (SHARE, ["package.xml"]),
]
for source_dir, pattern in (("config", "*.yaml"), ("config/offline", "*.yaml"), ("launch", "*.py")):
    files = sorted(glob(os.path.join(source_dir, pattern)))
    if files:
        data_files.append((os.path.join(SHARE, source_dir), files))
data_files += tree_data_files("msg_defs", os.path.join(SHARE, "msg_defs"))

#: Commands that build a wheel (``pip install``, ``pip install -e``, ``python -m build``).
WHEEL_COMMANDS = {"bdist_wheel", "editable_wheel"}
LAUNCHER = """#!/usr/bin/env python3
# `ros2 run {package} {name}` after a pip install: runs {target} (written by setup.py).
import sys

from {module} import {function}

sys.exit({function}())
"""


def ros2_run_launchers(build_dir):
    """One executable launcher per console script in ``build_dir``, for a wheel's ``lib/<package>/``.

    A wheel ignores setup.cfg's ``script_dir`` / ``install_scripts`` (pip puts the console scripts in the
    environment's ``bin/``), while ``ros2 run`` runs ``<prefix>/lib/<package>/<command>`` of the prefix the
    ament index gives (``<env>/share/ament_index``, which the wheel installs). colcon builds need none: they
    put the console scripts there themselves.
    """
    os.makedirs(build_dir, exist_ok=True)
    paths = []
    for spec in CONSOLE_SCRIPTS:
        name, target = (part.strip() for part in spec.split("="))
        module, function = target.split(":")
        path = os.path.join(build_dir, name)
        with open(path, "w", encoding="utf-8") as f:
            f.write(LAUNCHER.format(package=PACKAGE_NAME, name=name, target=target, module=module,
                                    function=function))
        os.chmod(path, 0o755)
        paths.append(os.path.relpath(path, HERE))
    return paths


if WHEEL_COMMANDS & set(sys.argv):
    data_files.append((os.path.join("lib", PACKAGE_NAME),
                       ros2_run_launchers(os.path.join(HERE, "build", "ros2_run_launchers"))))

# The same folders again as package data (marine_adaptive_control/config, .../msg_defs), so that a plain
# `pip install` (no colcon, no ament index) finds them too; see marine_adaptive_control/runs/package_data.py.
# Data-only subpackages mapped onto the top-level folders: the files stay where ROS users expect them.
DATA_PACKAGES = {f"{PACKAGE_NAME}.{name}": name for name in ("config", "msg_defs")}

setup(
    name=PACKAGE_NAME,
    version=read_version(),
    packages=find_packages(
        include=[
            "marine_adaptive_control",
            "marine_adaptive_control.*",
            "marine_sim",
            "marine_sim.*",
            "marine_vehicle_data",
            "marine_vehicle_data.*",
        ],
        exclude=["test", "test.*"],
    ) + sorted(DATA_PACKAGES),
    package_dir=DATA_PACKAGES,
    package_data={pkg: ["*.yaml", "*.md", "**/*.msg"] for pkg in DATA_PACKAGES},
    data_files=data_files,
    install_requires=["setuptools"],
    maintainer="marine_adaptive_control maintainers",
    maintainer_email="maintainer@example.com",
    description="Cascaded adaptive control of ocean vehicles with significant actuator dynamics.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": CONSOLE_SCRIPTS,
    },
)
