"""Packaging checks: package.xml, setup.py and the colcon install space.

The install-space tests need a colcon build (``install/``) whose ``setup.bash`` is sourced, as
``bash scripts/dev.sh test`` arranges. Run any other way without one, they are skipped; under
dev.sh (``MARINE_ADAPTIVE_CONTROL_DEV_ENV=1``) a missing install space fails them instead.
"""

import ast
import importlib
import os
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

pytestmark = pytest.mark.offline

PKG = "marine_adaptive_control"
REPO_ROOT = Path(__file__).resolve().parent.parent
UNDER_DEV_SH = os.environ.get("MARINE_ADAPTIVE_CONTROL_DEV_ENV") == "1"

# rosdep keys package.xml must declare (see README and requirements.txt).
REQUIRED_EXEC_DEPENDS = {
    "rclpy", "std_msgs", "geometry_msgs", "nav_msgs", "sensor_msgs", "rosgraph_msgs",
    "builtin_interfaces", "ament_index_python", "python3-numpy", "python3-yaml",
    "python3-matplotlib",
}
REQUIRED_TEST_DEPENDS = {"python3-pytest", "python3-hypothesis"}


def _not_available(reason):
    """Skip outside dev.sh; fail under it, where the install space must exist."""
    if UNDER_DEV_SH:
        pytest.fail(f"{reason} (running under scripts/dev.sh, so this is an error)")
    pytest.skip(f"{reason}; run `bash scripts/dev.sh test` to build and test the install space")


def console_scripts():
    """The ``CONSOLE_SCRIPTS`` list literal from setup.py, read without running setup.py."""
    tree = ast.parse((REPO_ROOT / "setup.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "CONSOLE_SCRIPTS" for t in node.targets
        ):
            return ast.literal_eval(node.value)
    raise AssertionError("setup.py has no module-level CONSOLE_SCRIPTS = [...] list")


def parse_console_script(spec):
    """``'name = pkg.module:func'`` -> ``('name', 'pkg.module', 'func')``."""
    name, _, target = (part.strip() for part in spec.partition("="))
    module, _, attr = target.partition(":")
    return name, module.strip(), attr.strip()


def package_xml():
    return ET.parse(REPO_ROOT / "package.xml").getroot()


@pytest.fixture(scope="module")
def install_prefix():
    """``install/marine_adaptive_control`` (colcon's default isolated layout) or ``install/``."""
    install = REPO_ROOT / "install"
    for prefix in (install / PKG, install):
        if (prefix / "share" / "ament_index" / "resource_index" / "packages" / PKG).exists():
            return prefix
    _not_available(f"no colcon install space for {PKG} under {install}")


@pytest.fixture(scope="module")
def ament_prefix(install_prefix):
    """The prefix ``ros2 run`` would use: ``ament_index_python.get_package_prefix``."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    except ImportError:
        _not_available("ament_index_python is not importable (not in the project .venv?)")
    try:
        return Path(get_package_prefix(PKG))
    except (PackageNotFoundError, OSError):  # OSError: AMENT_PREFIX_PATH unset
        _not_available(
            f'{PKG} is not on AMENT_PREFIX_PATH={os.environ.get("AMENT_PREFIX_PATH", "")!r} '
            '(install/setup.bash not sourced)'
        )


# --- package.xml and setup.py (no build needed) ----------------------------------------------


def test_package_xml_is_format3_ament_python():
    root = package_xml()
    assert root.tag == "package"
    assert root.get("format") == "3"
    assert root.findtext("name") == PKG
    assert root.findtext("export/build_type") == "ament_python"
    assert root.findtext("license") == "Apache-2.0"


def test_package_xml_declares_dependencies():
    root = package_xml()
    exec_depends = {e.text.strip() for e in root.findall("exec_depend")}
    test_depends = {e.text.strip() for e in root.findall("test_depend")}
    assert REQUIRED_EXEC_DEPENDS <= exec_depends, REQUIRED_EXEC_DEPENDS - exec_depends
    assert REQUIRED_TEST_DEPENDS <= test_depends, REQUIRED_TEST_DEPENDS - test_depends


def test_package_xml_passes_catkin_pkg():
    # colcon identifies the package through catkin_pkg; if it rejects package.xml (an invalid
    # maintainer e-mail is enough) colcon silently treats the package as plain "python".
    catkin_pkg_package = pytest.importorskip("catkin_pkg.package")
    package = catkin_pkg_package.parse_package(str(REPO_ROOT / "package.xml"))
    package.validate()
    assert package.name == PKG
    assert package.package_format == 3
    assert package.get_build_type() == "ament_python"
    assert package.maintainers, "package.xml needs a maintainer"


def test_version_matches_package():
    import marine_adaptive_control

    assert package_xml().findtext("version") == marine_adaptive_control.__version__


def test_setup_py_has_console_scripts():
    scripts = console_scripts()
    assert len(scripts) >= 1
    names = [parse_console_script(spec)[0] for spec in scripts]
    assert "reproduce" in names
    assert len(names) == len(set(names)), f"duplicate console script names: {names}"


@pytest.mark.parametrize("spec", console_scripts())
def test_console_script_target_is_importable_main(spec):
    name, module_name, attr = parse_console_script(spec)
    assert name and module_name, f"malformed console script entry {spec!r}"
    assert attr == "main", f"{spec!r}: entry points should target a main(args=None) function"
    module = importlib.import_module(module_name)
    assert callable(getattr(module, attr, None)), f"{module_name}.{attr} is not callable"


# --- the colcon build and install space --------------------------------------------------------


def test_colcon_lists_ament_python():
    colcon = shutil.which("colcon")
    if colcon is None:
        pytest.skip("colcon is not on PATH")
    result = subprocess.run(
        [colcon, "--log-base", os.devnull, "list", "--base-paths", str(REPO_ROOT)],
        capture_output=True, text=True, timeout=120, check=True,
    )
    lines = [line.split() for line in result.stdout.splitlines() if line.strip()]
    assert lines, f"colcon list found no package:\n{result.stderr}"
    entries = {fields[0]: fields[-1] for fields in lines}
    assert entries.get(PKG) == "(ros.ament_python)", (
        f'colcon list says {entries.get(PKG)!r}; "(python)" means catkin_pkg rejected '
        'package.xml (see `colcon --log-level debug list`)\n' + result.stdout
    )


def test_ament_index_marker_installed(install_prefix):
    marker = install_prefix / "share" / "ament_index" / "resource_index" / "packages" / PKG
    assert marker.is_file()


def test_get_package_prefix_is_this_install(ament_prefix, install_prefix):
    # A stale install elsewhere on AMENT_PREFIX_PATH would shadow this build for `ros2 run`.
    assert ament_prefix.resolve() == install_prefix.resolve()


def test_reproduce_is_where_ros2_run_looks(ament_prefix):
    exe = ament_prefix / "lib" / PKG / "reproduce"
    assert exe.is_file(), f"{exe} missing: check setup.cfg install_scripts"
    assert os.access(exe, os.X_OK), f"{exe} is not executable"


@pytest.mark.parametrize("spec", console_scripts())
def test_every_console_script_installed(ament_prefix, spec):
    name = parse_console_script(spec)[0]
    exe = ament_prefix / "lib" / PKG / name
    assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing or not executable"
    first_line = exe.read_text(encoding="utf-8").splitlines()[0]
    assert first_line.startswith("#!"), f"{exe} has no shebang"
    interpreter = first_line[2:].strip().split()[0]
    assert Path(interpreter).exists(), (
        f"{exe} runs {interpreter}, which does not exist (stale build? run scripts/dev.sh build)"
    )


def test_share_files_installed(install_prefix):
    share = install_prefix / "share" / PKG
    expected = ["package.xml"]
    expected += [f"config/{p.name}" for p in sorted((REPO_ROOT / "config").glob("*.yaml"))]
    expected += [f"launch/{p.name}" for p in sorted((REPO_ROOT / "launch").glob("*.py"))]
    msg_defs = REPO_ROOT / "msg_defs"
    expected += [
        str(p.relative_to(REPO_ROOT)) for p in sorted(msg_defs.rglob("*"))
        if p.is_file() and not any(part.startswith(".") for part in p.relative_to(msg_defs).parts)
    ]
    missing = [rel for rel in expected if not (share / rel).is_file()]
    assert not missing, f"not installed under {share} (rebuild?): {missing}"
    assert len(expected) >= 1


def test_installed_metadata_version(install_prefix):
    infos = sorted(install_prefix.glob(f"lib/python3*/site-packages/{PKG}-*.egg-info/PKG-INFO"))
    if not infos:
        pytest.skip("no egg-info in the install space (a --symlink-install build?)")
    assert len(infos) == 1, f"more than one installed egg-info: {infos}"
    fields = dict(
        line.split(": ", 1) for line in infos[0].read_text(encoding="utf-8").splitlines()
        if ": " in line and not line.startswith(" ")
    )
    assert fields["Version"] == package_xml().findtext("version")


def test_ament_index_finds_message_definitions(install_prefix):
    # In PyPI mode the .msg files sit under .venv/share, found only with the venv prefix on
    # AMENT_PREFIX_PATH (scripts/dev.sh adds it); with a system ROS, under /opt/ros/jazzy/share.
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
    except ImportError:
        _not_available("ament_index_python is not importable (not in the project .venv?)")
    found = []
    for package, msg in (("std_msgs", "Float64"), ("geometry_msgs", "Twist"),
                         ("nav_msgs", "Odometry"), ("sensor_msgs", "Imu")):
        try:
            share = Path(get_package_share_directory(package))
        except (PackageNotFoundError, OSError):  # OSError: AMENT_PREFIX_PATH unset
            _not_available(f"{package} is not in the ament index (AMENT_PREFIX_PATH lacks its prefix)")
        assert (share / "msg" / f"{msg}.msg").is_file(), share
        found.append(package)
    assert len(found) == 4
