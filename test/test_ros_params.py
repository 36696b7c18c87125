"""RunSettings as ROS 2 parameters (marine_adaptive_control.ros.ros_params), in-process with rclpy."""

import itertools
import math
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from marine_adaptive_control.ros.ros_params import SettingsParameters, declare_extra, unflatten  # noqa: E402
from marine_adaptive_control.runs import examples  # noqa: E402
from marine_adaptive_control.runs.settings import SettingsError, load_yaml, parameter_table  # noqa: E402

pytestmark = pytest.mark.offline

CONFIG = Path(__file__).resolve().parent.parent / "config"
_names = itertools.count()


@pytest.fixture(scope="module")
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=[])
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture
def make_node(context):
    nodes = []

    def make(*cli):
        node = Node(f"params_test_{next(_names)}", context=context, cli_args=["--ros-args", *cli] if cli else None,
                    start_parameter_services=False, enable_rosout=False)
        nodes.append(node)
        return node

    yield make
    for n in nodes:
        n.destroy_node()


@pytest.mark.parametrize("config", sorted(p.name for p in CONFIG.glob("*.yaml")))
def test_params_file_gives_the_same_settings_as_load_yaml(make_node, config):
    node = make_node("--params-file", str(CONFIG / config))
    sp = SettingsParameters(node, check=examples.make_controller)
    expected = load_yaml(CONFIG / config)
    # the file may leave a map entry out; the declared default is then the example default
    assert sp.settings.replace(true_values={}, initial_estimates={}) == \
        expected.replace(true_values={}, initial_estimates={})
    assert examples.true_values(sp.settings) == examples.true_values(expected)
    assert examples.initial_estimates(sp.settings) == examples.initial_estimates(expected)
    assert sp.unknown_overrides() == []


def test_every_field_declared_with_descriptor(make_node):
    node = make_node("-p", "vehicle:=nomoto_ship")
    sp = SettingsParameters(node, live=("gains.",))
    rows = parameter_table(sp.settings)
    assert len(rows) > 20
    for name, value, desc, unit, (lo, hi), choices in rows:
        assert node.has_parameter(name), name
        d = node.describe_parameter(name)
        assert d.description.startswith(desc.split(":")[0]), name
        if unit:
            assert f"[{unit}]" in d.description, name
        assert d.read_only == (not name.startswith("gains.")), name
        scalar = isinstance(value, (int, float)) and not isinstance(value, bool)
        finite = lo is not None and hi is not None and math.isfinite(lo) and math.isfinite(hi)
        has_range = bool(d.floating_point_range) or bool(d.integer_range)
        assert has_range == (scalar and finite), name
        if choices:
            assert all(c in d.additional_constraints for c in choices), name
    # per-vehicle maps come from the vehicle's names
    assert {n for n in sp.names if n.startswith("true_values.")} == {"true_values.m", "true_values.d", "true_values.T"}
    assert node.get_parameter("initial_estimates.T").value == pytest.approx(0.5)  # half the true T = 1
    r = node.describe_parameter("sample_rate_hz").floating_point_range[0]
    assert (r.from_value, r.to_value) == (0.1, 1e4)
    assert node.describe_parameter("substeps").integer_range[0].to_value == 100000


def test_set_refused_with_reason_and_accepted_when_valid(make_node):
    node = make_node("--params-file", str(CONFIG / "rov_speed.yaml"))
    changes = []
    sp = SettingsParameters(node, live=("gains.",), check=examples.make_controller,
                            on_change=lambda s, names: changes.append((s, names)))
    [res] = node.set_parameters([Parameter("gains.k_u", value=[-1.0])])
    assert not res.successful and "gains.k_u" in res.reason and "minimum" in res.reason
    [res] = node.set_parameters([Parameter("gains.gamma", value=[1.0, 2.0, 3.0])])   # q = 2 for the ROV
    assert not res.successful and "gains.gamma" in res.reason
    [res] = node.set_parameters([Parameter("gains.k", value=[float("nan")])])
    assert not res.successful and "NaN" in res.reason
    [res] = node.set_parameters([Parameter("vehicle", value="nomoto_ship")])
    assert not res.successful and "read-only" in res.reason
    assert changes == [] and sp.settings.gains.k_u == load_yaml(CONFIG / "rov_speed.yaml").gains.k_u
    [res] = node.set_parameters([Parameter("gains.k_u", value=[4.0])])
    assert res.successful
    assert sp.settings.gains.k_u == (4.0,) and list(node.get_parameter("gains.k_u").value) == [4.0]
    assert len(changes) == 1 and changes[0][1] == ["gains.k_u"]


@pytest.mark.parametrize("override, match", [
    ("sample_rate_hz:=0.0", "sample_rate_hz"),                  # outside the descriptor's range
    ("mode:=attitude", "mode"),                                 # not a choice
    ("vehicle:=submarine", "vehicle"),
    ("duration_s:=10", "duration_s"),                           # integer where a float is declared
    ("true_values.T:=-1.0", "true_values.T"),
    ("reference.schedule_values:=[1.0,2.0]", "schedule_values"),  # one switch time, n = 1
])
def test_bad_start_values_raise_settings_error(make_node, override, match):
    node = make_node("-p", override)
    with pytest.raises(SettingsError, match=match):
        SettingsParameters(node, check=examples.make_controller)


def test_unknown_overrides_reported(make_node):
    node = make_node("-p", "gains.kk:=[1.0]", "-p", "true_values.d:=2.0")   # d is the ship's, not the ROV's
    sp = SettingsParameters(node)
    assert sp.unknown_overrides() == ["gains.kk", "true_values.d"]


def test_declare_extra(make_node):
    node = make_node("-p", "publish_rate_hz:=20.0")
    assert declare_extra(node, "publish_rate_hz", 50.0, "rate", "Hz", 1.0, 1000.0) == 20.0
    assert node.describe_parameter("publish_rate_hz").read_only
    node = make_node("-p", "publish_rate_hz:=5000.0")
    with pytest.raises(SettingsError, match="publish_rate_hz"):
        declare_extra(node, "publish_rate_hz", 50.0, "rate", "Hz", 1.0, 1000.0)


def test_unflatten():
    assert unflatten({"a.b": 1, "a.c": 2, "d": 3}) == {"a": {"b": 1, "c": 2}, "d": 3}


def test_length_rules_name_the_vehicles_actuators_and_a_change_is_checked_without_a_controller(make_node):
    """Descriptors state each list's length rule with the registry's names; a bad length is refused by
    the resolution alone (no ``check`` callback, so no controller is built).
    """
    node = make_node("--params-file", str(CONFIG / "vessel_velocity.yaml"))
    sp = SettingsParameters(node, live=("gains.",))
    assert sp.resolved.vehicle.name == "vessel_3dof" and sp.resolved.per["gains.k_u"] == (0.44,) * 4
    desc = node.describe_parameter("gains.k_u")
    assert "1 value or 4 (main_port, main_starboard, tunnel_bow, tunnel_stern)" in desc.additional_constraints
    assert "7 (m11, m22, m23, m33, d11, d22, d33)" in node.describe_parameter("gains.gamma").additional_constraints
    result = node.set_parameters([Parameter("gains.k_u", value=[1.0, 2.0])])[0]
    assert not result.successful
    assert "gains.k_u: expected 1 or 4 values, got 2 (one per main_port" in result.reason
    before = sp.resolved
    assert node.set_parameters([Parameter("gains.k_u", value=[4.0, 4.0, 5.0, 5.0])])[0].successful
    assert sp.resolved is not before and sp.resolved.per["gains.k_u"] == (4.0, 4.0, 5.0, 5.0)
    assert sp.settings.gains.k_u == (4.0, 4.0, 5.0, 5.0)


def test_a_damping_form_declares_its_own_parameter_names(make_node):
    node = make_node("-p", "vehicle:=rov_surge:linear+bias", "-p", "true_values.d1:=77.6", "-p", "true_values.b:=-20.0")
    sp = SettingsParameters(node, check=examples.make_controller)
    assert sp.settings.vehicle == "rov_surge:linear+bias"
    assert examples.true_values(sp.settings) == {"m": 4.0, "d1": 77.6, "b": -20.0, "T": 1.0}
    assert node.has_parameter("initial_estimates.b") and not node.has_parameter("true_values.d0")
    assert sp.resolved.vehicle.spec().regressor.names == ("m", "d1", "b")
