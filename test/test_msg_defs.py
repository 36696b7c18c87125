"""msg_defs/ holds verbatim Jazzy .msg files, and schema_text() lays them out as rosbag2 does."""

import os
from pathlib import Path

import pytest

from marine_adaptive_control.logs.mcap_io import msgdefs
from marine_adaptive_control.logs.mcap_io.errors import MsgDefinitionError, MsgDefinitionNotFoundError
from marine_adaptive_control.logs.mcap_io.msgdefs import (
    PUBLISHED_TYPES,
    SEPARATOR,
    dependency_closure,
    find_installed_msg,
    parse_msg_dependencies,
    schema_text,
)

pytestmark = pytest.mark.offline

REPO_ROOT = Path(__file__).resolve().parent.parent
DEFS = REPO_ROOT / "msg_defs"
DEF_FILES = sorted(DEFS.glob("*/msg/*.msg"))


def type_of(path):
    """msg_defs/<pkg>/msg/<Type>.msg -> 'pkg/Type'."""
    return f"{path.parent.parent.name}/{path.stem}"


def blocks(text):
    """Split ros2msg schema text into [(name or None, text)] by the rosbag2 separator."""
    parts = text.split(f"\n{SEPARATOR}\n")
    out = [(None, parts[0])]
    for part in parts[1:]:
        first, _, rest = part.partition("\n")
        assert first.startswith("MSG: "), first
        out.append((first[len("MSG: "):], rest))
    return out


def test_published_types_are_the_package_topics():
    assert set(PUBLISHED_TYPES) == {
        "nav_msgs/msg/Odometry", "geometry_msgs/msg/AccelStamped", "sensor_msgs/msg/JointState",
        "sensor_msgs/msg/Imu", "std_msgs/msg/Float64MultiArray", "std_msgs/msg/Float64", "rosgraph_msgs/msg/Clock",
        "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/TwistStamped", "geometry_msgs/msg/WrenchStamped",
        "diagnostic_msgs/msg/DiagnosticArray",
    }


def test_every_dependency_of_every_published_type_is_present_and_nothing_else():
    needed = set()
    for type_name in PUBLISHED_TYPES:
        needed.update(dependency_closure(type_name, DEFS))  # raises if a file is missing
    assert {type_of(p) for p in DEF_FILES} == needed
    assert {"std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/PoseWithCovariance",
            "geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion",
            "geometry_msgs/Twist", "geometry_msgs/TwistWithCovariance", "geometry_msgs/Vector3",
            "geometry_msgs/Accel", "std_msgs/MultiArrayLayout",
            "std_msgs/MultiArrayDimension"} <= needed


@pytest.mark.parametrize("path", DEF_FILES, ids=[type_of(p) for p in DEF_FILES])
def test_msg_defs_equal_the_installed_jazzy_files(path):
    installed = find_installed_msg(type_of(path))
    if installed is None:
        pytest.skip(f'{type_of(path)} is not installed (no ament index entry, not under '
                    f'{os.path.join(os.sys.prefix, "share")})')
    ours, theirs = path.read_bytes(), installed.read_bytes()
    if ours != theirs:  # tolerate one trailing newline of difference, nothing else
        assert ours.rstrip(b"\n") == theirs.rstrip(b"\n"), f"{path} differs from {installed}"
        assert abs(len(ours) - len(theirs)) <= 1


def test_readme_names_source_and_license():
    text = (DEFS / "README.md").read_text(encoding="utf-8")
    assert "Jazzy" in text and "Apache-2.0" in text


def test_default_defs_dir_is_the_source_tree_without_an_install(monkeypatch):
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    assert msgdefs.default_defs_dir() == DEFS


def test_default_defs_dir_prefers_the_installed_share(monkeypatch, tmp_path):
    pytest.importorskip("ament_index_python")
    share = tmp_path / "share"
    marker = share / "ament_index" / "resource_index" / "packages" / "marine_adaptive_control"
    marker.parent.mkdir(parents=True)
    marker.write_text("")
    installed = share / "marine_adaptive_control" / "msg_defs"
    installed.mkdir(parents=True)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    assert msgdefs.default_defs_dir() == installed


# --- parsing .msg text ---------------------------------------------------------------------

def test_parse_dependencies_handles_the_msg_grammar():
    text = "\n".join([
        "# a comment naming geometry_msgs/Fake",
        "   # indented comment",
        "",
        "int32 FOO=1",
        'string BAR = "x # not a comment"',
        "uint8[] data",
        "float64[36] covariance",
        "int8[<=4] bounded",
        "string<=10 name",
        "string<=10[<=3] names",
        "string[] labels",
        "Header header",
        "Point position  # same package",
        "geometry_msgs/Vector3[] vectors",
        "geometry_msgs/msg/Quaternion q",
        "builtin_interfaces/Time[2] stamps",
        "float64 x 1.5",
        "Point other",
    ])
    assert parse_msg_dependencies(text, "my_pkg") == (
        "builtin_interfaces/Time", "geometry_msgs/Quaternion", "geometry_msgs/Vector3",
        "my_pkg/Point", "std_msgs/Header",
    )


@pytest.mark.parametrize("line", ["int32", "float64[x] a", "geometry_msgs/Point X=1",
                                  "int32<=5 a", "[] a"])
def test_parse_dependencies_rejects_malformed_lines(line):
    with pytest.raises(MsgDefinitionError):
        parse_msg_dependencies(line, "p")


# --- schema text -----------------------------------------------------------------------------

@pytest.mark.parametrize("type_name", PUBLISHED_TYPES)
def test_schema_text_follows_the_rosbag2_layout(type_name):
    text = schema_text(type_name, DEFS)
    parsed = blocks(text)
    pkg, name = type_name.split("/msg/")
    assert parsed[0][1] == (DEFS / pkg / "msg" / f"{name}.msg").read_text(encoding="utf-8")
    names = [n for n, _ in parsed[1:]]
    assert len(names) == len(set(names)), "a dependency appears twice"
    assert all("/msg/" not in n for n in names)
    assert names == list(dependency_closure(type_name, DEFS)[1:])
    # Exact bytes: root, then "\n" + 80 '=' + "\nMSG: pkg/Type\n" + verbatim text per dependency.
    expected = parsed[0][1] + "".join(
        "\n" + "=" * 80 + f"\nMSG: {n}\n"
        + (DEFS / n.split("/")[0] / "msg" / f'{n.split("/")[1]}.msg').read_text(encoding="utf-8")
        for n in names)
    assert text == expected
    for line in text.splitlines():
        assert not line.startswith("MSG: ") or line.count("/") == 1


def test_odometry_dependencies_are_depth_first_in_rosbag2_order():
    # rosbag2 visits each definition's dependencies in std::set (sorted) order, depth first.
    assert [n for n, _ in blocks(schema_text("nav_msgs/msg/Odometry", DEFS))[1:]] == [
        "geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose", "geometry_msgs/Point",
        "geometry_msgs/Quaternion", "geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist",
        "geometry_msgs/Vector3", "std_msgs/Header", "builtin_interfaces/Time",
    ]
    assert schema_text("nav_msgs/Odometry", DEFS) == schema_text("nav_msgs/msg/Odometry", DEFS)


def test_float64_has_no_dependencies():
    text = schema_text("std_msgs/msg/Float64", DEFS)
    assert SEPARATOR not in text
    assert text == (DEFS / "std_msgs" / "msg" / "Float64.msg").read_text(encoding="utf-8")


@pytest.mark.parametrize("type_name", PUBLISHED_TYPES)
def test_mcap_ros2_parses_every_schema(type_name):
    pytest.importorskip("mcap_ros2")
    from mcap_ros2._dynamic import generate_dynamic
    assert type_name in generate_dynamic(type_name, schema_text(type_name, DEFS))


def write_msg(root, type_name, text):
    pkg, name = type_name.split("/")
    path = root / pkg / "msg" / f"{name}.msg"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")


def test_shared_dependencies_appear_once_and_same_package_names_resolve(tmp_path):
    write_msg(tmp_path, "a/Root", "B b\nC c\nHeader h\n")
    write_msg(tmp_path, "a/B", "d/D x\n")
    write_msg(tmp_path, "a/C", "d/D[] xs\nB b\n")
    write_msg(tmp_path, "d/D", "float64 v\n")
    write_msg(tmp_path, "std_msgs/Header", "string frame_id\n")
    text = schema_text("a/msg/Root", tmp_path)
    assert [n for n, _ in blocks(text)[1:]] == ["a/B", "d/D", "a/C", "std_msgs/Header"]


def test_missing_dependency_and_cycle_raise(tmp_path):
    write_msg(tmp_path, "a/Root", "a/Missing m\n")
    with pytest.raises(MsgDefinitionNotFoundError):
        schema_text("a/msg/Root", tmp_path)
    write_msg(tmp_path, "b/X", "Y y\n")
    write_msg(tmp_path, "b/Y", "X x\n")
    with pytest.raises(MsgDefinitionError, match="cyclic"):
        schema_text("b/msg/X", tmp_path)
    with pytest.raises(MsgDefinitionError):
        schema_text("not a type", tmp_path)


def test_refreshing_from_the_installed_files_reproduces_msg_defs(tmp_path):
    if any(find_installed_msg(type_of(p)) is None for p in DEF_FILES):
        pytest.skip("the Jazzy .msg files are not installed here")
    written = msgdefs.copy_installed_defs(tmp_path)
    assert [p.relative_to(tmp_path) for p in written] == [p.relative_to(DEFS) for p in DEF_FILES]
    for path in written:
        assert path.read_bytes() == (DEFS / path.relative_to(tmp_path)).read_bytes()
