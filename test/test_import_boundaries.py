"""Import boundaries between the packages, checked on every source file (function-level imports too).

* ``marine_adaptive_control.core`` imports numpy, the standard library and itself only;
* ``marine_sim`` imports numpy, the standard library, itself and ``marine_vehicle_data`` only;
* ``marine_vehicle_data`` imports the standard library and itself only;
* only the node modules (``marine_adaptive_control/ros/nodes``) and the ROS bridge import rclpy or a
  ROS message / interface package (the ROS-facing parameter module ``ros_params`` too);
* ``marine_adaptive_control.logs.mcap_io`` imports no rclpy;
* the layers — numerical core → vehicles and plants → runs → campaigns and tuning → logs → ROS → CLI —
  each import only from the layers to their left (:data:`LAYERS`), so a library module never imports ``cli``;
* there is no import cycle between the modules of the three packages;
* imports inside a function are for optional dependencies only (:data:`OPTIONAL`);
* a ``cli`` module holds its command line only: no class, and no function but ``build_parser``, ``main`` and
  private helpers (``_name``) of at most :data:`CLI_HELPER_MAX_LINES` lines that turn options into the library's
  arguments or output (the library code a command runs is in the layers to the left).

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
ROS_ALLOWED = ("marine_adaptive_control.ros.nodes", "marine_adaptive_control.ros.ros_bridge",
               "marine_adaptive_control.ros.ros_params")


#: The layers, left to right: a module may import from its own layer and those to its left. A module belongs
#: to the layer of the longest module prefix listed here; ``__main__`` modules are entry points (CLI).
LAYERS = {
    "base": ("marine_adaptive_control",),   # the top package's __init__: the version only
    "core": ("marine_adaptive_control.core",),
    "vehicles": ("marine_vehicle_data", "marine_sim", "marine_adaptive_control.vehicles",
                 "marine_adaptive_control.vehicles.frames"),
    "runs": tuple(f"marine_adaptive_control.{m}" for m in (
        "runs", "package_data", "example_registry", "settings", "overrides", "vehicle_settings", "assembly", "analysis",
        "batch_runs", "sensor_runs", "sensor_streams", "examples", "plotting", "run_budget",
        "live_gains")),
    "campaigns": tuple(f"marine_adaptive_control.{m}" for m in (
        "campaigns", "campaign_draws", "campaign_space", "campaign_report", "campaign_store", "campaign_cluster",
        "single_run_campaign", "tuning",
        "shipping_checks")),
    "logs": tuple(f"marine_adaptive_control.{m}" for m in (
        "logs", "mcap_io", "offline_log", "log_report", "log_identification", "message_layouts", "estimates_store")),
    "ros": tuple(f"marine_adaptive_control.{m}" for m in ("ros", "nodes", "ros_bridge", "ros_params", "main_job")),
    "cli": ("marine_adaptive_control.cli",),
}
ORDER = list(LAYERS)
#: Optional dependencies, the only imports allowed inside a function: plots, the campaign cluster and its
#: Parquet files, the gain search, ROS (in the modules that must import without it: the ROS bridge, which
#: the log tools use offline, and replay's report-only mode), the ament index (absent in a plain pip
#: install) and mcap_ros2's CDR codec (only when messages are decoded or encoded).
OPTIONAL = {"matplotlib", "dask", "distributed", "pyarrow", "optuna", "ament_index_python", "mcap_ros2"} | ROS
PACKAGES = ("marine_adaptive_control", "marine_sim", "marine_vehicle_data")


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
    bad = [f"{path.relative_to(ROOT)} imports {name}" for path in sources("marine_adaptive_control/logs/mcap_io")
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


def all_modules():
    return {module_name(path): path for top in PACKAGES for path in sources(top)}


def layer_of(mod: str) -> str:
    if mod.endswith(".__main__"):
        return "cli"
    best, layer = -1, None
    for name, prefixes in LAYERS.items():
        for prefix in prefixes:
            if (mod == prefix or mod.startswith(prefix + ".")) and len(prefix) > best:
                best, layer = len(prefix), name
    return layer


def package_graph():
    """{module: {module it imports}} over the three packages (``from pkg import mod`` resolved to ``pkg.mod``)."""
    mods = all_modules()

    def resolve(name):
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name

    graph = {}
    for mod, path in mods.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        edges = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                edges |= {resolve(a.name) for a in node.names if a.name.split(".")[0] in PACKAGES}
            elif isinstance(node, ast.ImportFrom):
                if node.level == 0:
                    base = node.module
                else:
                    parts = package.split(".")
                    base = ".".join(parts[:len(parts) - (node.level - 1)] + ([node.module] if node.module else []))
                if base.split(".")[0] in PACKAGES:
                    edges |= {f"{base}.{a.name}" if f"{base}.{a.name}" in mods else resolve(base) for a in node.names}
        graph[mod] = edges - {mod, ""}
    return graph


def test_every_module_has_a_layer():
    assert [mod for mod in all_modules() if layer_of(mod) is None] == []


def test_layers_import_only_to_their_left():
    bad = [f"{mod} ({layer_of(mod)}) imports {dep} ({layer_of(dep)})"
           for mod, deps in package_graph().items() for dep in sorted(deps)
           if ORDER.index(layer_of(dep)) > ORDER.index(layer_of(mod))]
    assert bad == []


def test_no_library_module_imports_cli():
    bad = [f"{mod} imports {dep}" for mod, deps in package_graph().items() if layer_of(mod) != "cli"
           for dep in sorted(deps) if layer_of(dep) == "cli"]
    assert bad == []


def test_no_import_cycle():
    graph = package_graph()
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(v):                            # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert cycles == []


def function_level_imports(path: Path):
    """(line, top-level module name) of every import inside a function body of ``path``."""
    found = []

    def walk(node, in_function):
        for child in ast.iter_child_nodes(node):
            inside = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if in_function and isinstance(child, ast.Import):
                found.extend([(child.lineno, a.name.split(".")[0]) for a in child.names])
            elif in_function and isinstance(child, ast.ImportFrom):
                found.append((child.lineno, "." if child.level else child.module.split(".")[0]))
            walk(child, inside)

    walk(ast.parse(path.read_text(encoding="utf-8"), str(path)), False)
    return found


def test_function_level_imports_are_optional_dependencies_only():
    bad = [f"{path.relative_to(ROOT)}:{line} imports {root} inside a function"
           for path in all_modules().values() for line, root in function_level_imports(path) if root not in OPTIONAL]
    assert bad == []


@pytest.mark.parametrize("source, expected", [
    ("import json\ndef f():\n    import matplotlib\n", [(3, "matplotlib")]),
    ("def f():\n    if True:\n        from ..settings import x\n", [(3, ".")]),
    ("class A:\n    def m(self):\n        import yaml\n", [(3, "yaml")]),
    ("import yaml\n", []),
])
def test_the_checker_sees_imports_inside_functions(tmp_path, source, expected):
    f = tmp_path / "probe.py"
    f.write_text(source)
    assert function_level_imports(f) == expected


def test_offline_run_needs_no_ros():
    code = ("import sys\n"
            "for m in ('rclpy', 'std_msgs', 'nav_msgs', 'rcl_interfaces'): sys.modules[m] = None\n"
            "from marine_adaptive_control.runs.assembly import run\n"
            "from marine_adaptive_control.runs.settings import load_yaml\n"
            "from marine_adaptive_control.runs.settings import config_dir\n"
            "log = run(load_yaml(config_dir() / 'rov_speed.yaml').replace(duration_s=5.0))\n"
            "assert len(log) == 51\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr


#: Longest private helper a ``cli`` module may define (argument checks and conversions, a line of output).
CLI_HELPER_MAX_LINES = 25


def cli_definitions(path: Path):
    """(kind, name, lines) of every class and function defined at the top of ``path`` that a ``cli`` module may
    not hold: a class; a function other than ``build_parser`` and ``main``, unless private and short.
    """
    for node in ast.parse(path.read_text(encoding="utf-8"), str(path)).body:
        lines = getattr(node, "end_lineno", 0) - getattr(node, "lineno", 0) + 1
        if isinstance(node, ast.ClassDef):
            yield "class", node.name, lines
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name not in ("build_parser", "main"):
            if not node.name.startswith("_") or lines > CLI_HELPER_MAX_LINES:
                yield "function", node.name, lines


def test_cli_modules_hold_argparse_and_main_only():
    bad = [f"{path.relative_to(ROOT)}: {kind} {name} ({lines} lines)"
           for path in sources("marine_adaptive_control/cli") for kind, name, lines in cli_definitions(path)]
    assert bad == [], "library code belongs in the layers to the left of cli"


@pytest.mark.parametrize("source, expected", [
    ("def main():\n    pass\ndef build_parser():\n    pass\n", []),
    ("def _check(args):\n    pass\n", []),
    ("def estimate(args):\n    pass\n", [("function", "estimate", 2)]),
    ("def _long():\n" + "    x = 1\n" * 30, [("function", "_long", 31)]),
    ("class Process:\n    pass\n", [("class", "Process", 2)]),
])
def test_the_cli_rule_sees_classes_public_and_long_functions(tmp_path, source, expected):
    f = tmp_path / "probe.py"
    f.write_text(source)
    assert list(cli_definitions(f)) == expected
