"""The numerical core and the plant models import numpy (and the standard library) only."""

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORE_DIRS = [ROOT / "marine_adaptive_control" / "core", ROOT / "marine_sim" / "models"]
ALLOWED = {"numpy", "marine_adaptive_control", "marine_sim", "__future__"} | set(sys.stdlib_module_names)


def test_core_sources_import_only_numpy_and_stdlib():
    files = [p for d in CORE_DIRS for p in d.glob("*.py")]
    assert len(files) >= 8
    for path in files:
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            for name in names:
                assert name.split(".")[0] in ALLOWED, f"{path.name} imports {name}"


def test_core_runs_without_rclpy():
    code = ("import sys; sys.modules['rclpy'] = None\n"
            "import marine_adaptive_control.core.runner, marine_adaptive_control.examples, marine_sim.models\n"
            "from marine_adaptive_control.examples import run\n"
            "from marine_adaptive_control.settings import load_yaml\n"
            "from marine_adaptive_control.reproduce import config_dir\n"
            "log = run(load_yaml(config_dir() / 'rov_speed.yaml').replace(duration_s=5.0))\n"
            "assert len(log) == 51\n"
            "assert not any(m.startswith(('rclpy', 'std_msgs', 'nav_msgs')) for m in sys.modules if sys.modules[m])\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
