"""Import boundaries between the packages, checked on every source file (function-level imports too).

* ``marine_adaptive_control.core`` imports numpy, the standard library and itself only;
* ``marine_sim`` imports numpy, the standard library, itself and ``marine_vehicle_data`` only;
* ``marine_vehicle_data`` imports the standard library and itself only;
* only the node modules (``marine_adaptive_control/nodes``) and the ROS bridge import rclpy or a
  ROS message / interface package (the ROS-facing parameter module ``ros_params`` too);
* ``marine_adaptive_control.mcap_io`` imports no rclpy.

Imports are read with :mod:`ast` (``import x``, ``from x import y``, relative imports resolved), so an
import inside a function cannot slip through.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.offline

ROOT = Path(__file__).resolve().parents[1]
STDLIB = set(sys.stdlib_module_names) | {"__future__"}
#: ROS client library and interface packages (message types, parameter services, ament index).
ROS = {"rclpy", "std_msgs", "nav_msgs", "geometry_msgs", "sensor_msgs", "rosgraph_msgs", "builtin_interfaces",
       "rcl_interfaces", "diagnostic_msgs", "action_msgs", "lifecycle_msgs", "unique_identifier_msgs",
       "visualization_msgs", "tf2_msgs", "trajectory_msgs", "shape_msgs", "stereo_msgs", "actionlib_msgs",
       "rosidl_runtime_py", "rpyutils", "launch", "launch_ros"}
#: Modules of marine_adaptive_control allowed to import ROS packages (the nodes, the ROS bridge and the
#: ROS-parameter adapter of the settings).
ROS_ALLOWED = ("marine_adaptive_control.nodes", "marine_adaptive_control.ros_bridge",
               "marine_adaptive_control.ros_params")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports(path: Path):
    """Every absolute module name ``path`` imports, relative imports resolved against its package."""
    mod = module_name(path)
    package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                yield node.module
            else:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                yield ".".join(base + ([node.module] if node.module else []))


def sources(top: str):
    files = sorted((ROOT / top).rglob("*.py"))
    assert files, top
    return files


def violations(top, allowed_roots, allowed_prefixes=()):
    bad = []
    for path in sources(top):
        for name in imports(path):
            root = name.split(".")[0]
            if root in allowed_roots or name.startswith(tuple(allowed_prefixes)):
                continue
            bad.append(f"{path.relative_to(ROOT)} imports {name}")
    return bad


def test_core_imports_only_numpy_and_itself():
    assert violations("marine_adaptive_control/core", STDLIB | {"numpy"},
                      ("marine_adaptive_control.core",)) == []


def test_marine_sim_imports_only_numpy_itself_and_the_data_package():
    assert violations("marine_sim", STDLIB | {"numpy", "marine_sim", "marine_vehicle_data"}) == []


def test_data_package_imports_only_the_standard_library():
    assert violations("marine_vehicle_data", STDLIB | {"marine_vehicle_data"}) == []


def test_only_nodes_and_the_ros_bridge_import_ros():
    bad = []
    for path in sources("marine_adaptive_control"):
        mod = module_name(path)
        if mod.startswith(ROS_ALLOWED):
            continue
        bad += [f"{mod} imports {name}" for name in imports(path) if name.split(".")[0] in ROS]
    assert bad == []


def test_mcap_io_imports_no_rclpy():
    bad = [f"{path.relative_to(ROOT)} imports {name}" for path in sources("marine_adaptive_control/mcap_io")
           for name in imports(path) if name.split(".")[0] == "rclpy"]
    assert bad == []


@pytest.mark.parametrize("source, expected", [
    ("import rclpy", ["rclpy"]),
    ("def f():\n    from nav_msgs.msg import Odometry", ["nav_msgs.msg"]),
    ("from ..vehicles import get", ["marine_adaptive_control.vehicles"]),
    ("from . import laws", ["marine_adaptive_control.core"]),
])
def test_the_checker_sees_function_level_and_relative_imports(tmp_path, monkeypatch, source, expected):
    pkg = tmp_path / "marine_adaptive_control" / "core"
    pkg.mkdir(parents=True)
    f = pkg / "probe.py"
    f.write_text(source)
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert list(imports(f)) == expected


def test_offline_run_needs_no_ros():
    code = ("import sys\n"
            "for m in ('rclpy', 'std_msgs', 'nav_msgs', 'rcl_interfaces'): sys.modules[m] = None\n"
            "from marine_adaptive_control.assembly import run\n"
            "from marine_adaptive_control.settings import load_yaml\n"
            "from marine_adaptive_control.settings import config_dir\n"
            "log = run(load_yaml(config_dir() / 'rov_speed.yaml').replace(duration_s=5.0))\n"
            "assert len(log) == 51\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
