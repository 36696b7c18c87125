"""Packaging niceties: the tools without matplotlib, and a plain ``pip install`` (no colcon).

* Without matplotlib, ``reproduce`` and ``replay --report`` stop with one line that says "install
  matplotlib or use --no-plots" (no traceback, nothing half-written); with ``--no-plots`` they work.
  matplotlib is hidden from the tool's interpreter by a ``sitecustomize`` on ``PYTHONPATH`` that puts
  ``None`` into ``sys.modules['matplotlib']`` (so ``import matplotlib`` raises ImportError).
* A package installed with ``pip install --target`` (no ament index: ``AMENT_PREFIX_PATH`` unset) finds
  its ``config/`` and ``msg_defs/`` from any working directory: they ship as package data.
* With a colcon install on ``AMENT_PREFIX_PATH`` the share directory still wins.
* A ``pip install`` into an environment prefix puts every command where ``ros2 run`` looks for it.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from ros_processes import installed_or_module  # noqa: E402
from test_packaging import console_scripts

from marine_adaptive_control.logs.mcap_io import msgdefs
from marine_adaptive_control.runs import package_data
from marine_adaptive_control.runs.settings import config_dir

pytestmark = pytest.mark.offline

PKG = "marine_adaptive_control"
REPO_ROOT = Path(__file__).resolve().parent.parent
ADVICE = "install matplotlib or use --no-plots"
HIDE_MATPLOTLIB = "import sys\nsys.modules['matplotlib'] = None\n"




@pytest.fixture(scope="module")
def no_matplotlib_env(tmp_path_factory):
    shim = tmp_path_factory.mktemp("hide_matplotlib")
    (shim / "sitecustomize.py").write_text(HIDE_MATPLOTLIB)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(shim), os.environ.get("PYTHONPATH")])))
    probe = subprocess.run([sys.executable, "-c", "import matplotlib"], env=env, capture_output=True, text=True)
    assert probe.returncode != 0 and "import of matplotlib halted" in probe.stderr, "the shim did not hide matplotlib"
    return env


def _assert_advice(result, out_dir):
    assert result.returncode == 2, result.stderr
    assert ADVICE in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert not (out_dir / "summary.json").exists()


def test_reproduce_without_matplotlib_says_what_to_do(no_matplotlib_env, tmp_path):
    cmd = installed_or_module("reproduce", f"{PKG}.cli.reproduce")
    args = ["--example", "rov_speed", "--duration", "2", "--quiet", "--out", str(tmp_path)]
    r = subprocess.run(cmd + args, env=no_matplotlib_env, capture_output=True, text=True, timeout=120)
    _assert_advice(r, tmp_path / "rov_speed")
    r = subprocess.run(cmd + args + ["--no-plots"], env=no_matplotlib_env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "rov_speed" / "summary.json").read_text())
    assert "figures" not in summary and not list((tmp_path / "rov_speed").glob("*.png"))


def test_replay_report_without_matplotlib_says_what_to_do(no_matplotlib_env, tmp_path):
    pytest.importorskip("rclpy")
    from test_log_report import synthesize

    log = tmp_path / "run.mcap"
    synthesize(log, duration=2.0)
    cmd = installed_or_module("replay", f"{PKG}.ros.nodes.replay")
    r = subprocess.run(cmd + [str(log), "--report", str(tmp_path / "plots")], env=no_matplotlib_env,
                       capture_output=True, text=True, timeout=120)
    _assert_advice(r, tmp_path / "plots")
    r = subprocess.run(cmd + [str(log), "--report", str(tmp_path / "plain"), "--no-plots"], env=no_matplotlib_env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "plain" / "summary.json").is_file() and not list((tmp_path / "plain").glob("*.png"))


# --- where the data folders are found ------------------------------------------------------------------

def _fake_ament_prefix(root, folders):
    marker = root / "share" / "ament_index" / "resource_index" / "packages" / PKG
    marker.parent.mkdir(parents=True)
    marker.write_text("")
    for name in folders:
        (root / "share" / PKG / name).mkdir(parents=True)
    return root


def test_colcon_share_directory_wins(monkeypatch, tmp_path):
    pytest.importorskip("ament_index_python")
    prefix = _fake_ament_prefix(tmp_path, ["config", "msg_defs"])
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    assert config_dir() == prefix / "share" / PKG / "config"
    assert msgdefs.default_defs_dir() == prefix / "share" / PKG / "msg_defs"


def test_source_tree_without_an_install(monkeypatch):
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    assert package_data.data_dir("config") == REPO_ROOT / "config"
    assert (config_dir() / "rov_speed.yaml").is_file()


@pytest.fixture(scope="module")
def pip_target(tmp_path_factory):
    """The package pip-installed with ``--target`` from a copy of the source tree (no network, no deps)."""
    root = tmp_path_factory.mktemp("pip")
    src = root / "src"
    ignore = shutil.ignore_patterns(".venv", "build", "install", "log", "out", ".git", "__pycache__", "*.egg-info",
                                    ".pytest_cache", ".hypothesis")
    shutil.copytree(REPO_ROOT, src, ignore=ignore)   # pip builds in place: keep colcon's build/ out of it
    target = root / "target"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                        "--no-index", "--disable-pip-version-check", "--target", str(target), str(src)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return target


def test_pip_installed_package_finds_its_data_from_any_directory(pip_target, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "AMENT_PREFIX_PATH"}
    env["PYTHONPATH"] = str(pip_target)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    code = ("import json, marine_adaptive_control as m; from marine_adaptive_control.runs.settings import config_dir; "
            "from marine_adaptive_control.logs.mcap_io.msgdefs import default_defs_dir; "
            "print(json.dumps([m.__file__, str(config_dir()), str(default_defs_dir())]))")
    r = subprocess.run([sys.executable, "-c", code], cwd=elsewhere, env=env, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    module, config, defs = (Path(p) for p in json.loads(r.stdout))
    assert module.parent == pip_target / PKG               # the pip copy, not the source tree
    assert config == pip_target / PKG / "config" and defs == pip_target / PKG / "msg_defs"
    shipped = sorted(p.name for p in config.glob("*.yaml"))
    assert shipped == sorted(p.name for p in (REPO_ROOT / "config").glob("*.yaml")) and shipped
    assert (defs / "nav_msgs" / "msg" / "Odometry.msg").read_bytes() == \
        (REPO_ROOT / "msg_defs" / "nav_msgs" / "msg" / "Odometry.msg").read_bytes()
    # and the command runs with its default config from there
    r = subprocess.run([sys.executable, "-m", f"{PKG}.cli.reproduce", "--example", "ship_heading", "--duration", "2",
                        "--no-plots", "--quiet", "--out", "out"], cwd=elsewhere, env=env, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    summary = json.loads((elsewhere / "out" / "ship_heading" / "summary.json").read_text())
    assert Path(summary["config_file"]) == config / "ship_heading.yaml"


@pytest.fixture(scope="module")
def pip_prefix(tmp_path_factory):
    """The package pip-installed (a wheel, as ``pip install .`` builds it) into an environment prefix."""
    root = tmp_path_factory.mktemp("pip_prefix")
    src = root / "src"
    ignore = shutil.ignore_patterns(".venv", "build", "install", "log", "out", ".git", "__pycache__", "*.egg-info",
                                    ".pytest_cache", ".hypothesis")
    shutil.copytree(REPO_ROOT, src, ignore=ignore)
    prefix = root / "env"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                        "--no-index", "--disable-pip-version-check", "--prefix", str(prefix), str(src)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return prefix


def test_pip_install_puts_every_command_where_ros2_run_looks(pip_prefix, tmp_path):
    """``ros2 run marine_adaptive_control <command>`` runs ``<prefix>/lib/<package>/<command>`` of the prefix
    the ament index gives: a pip install registers its prefix (``share/ament_index``) and, besides the
    console scripts in ``bin/``, carries an executable launcher for each command there.
    """
    site = next(pip_prefix.glob("lib/python3*/site-packages"))
    env = dict(os.environ, AMENT_PREFIX_PATH=str(pip_prefix), PYTHONPATH=str(site))
    code = ("from ament_index_python.packages import get_package_prefix as g; "
            f"print(g('{PKG}'))")
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    prefix = Path(r.stdout.strip())
    assert prefix == pip_prefix
    names = sorted(spec.split("=")[0].strip() for spec in console_scripts())
    lib = prefix / "lib" / PKG
    assert sorted(p.name for p in lib.iterdir()) == names
    assert all(os.access(lib / name, os.X_OK) for name in names)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])   # python3 of this env
    r = subprocess.run([str(lib / "reproduce"), "--version"], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0 and r.stdout.strip().startswith("reproduce "), r.stdout + r.stderr
    r = subprocess.run([str(lib / "controller"), "--ros-args", "-p", "sample_rate_hz:=-1"], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "sample_rate_hz" in r.stdout + r.stderr, r.stdout + r.stderr   # the node itself
