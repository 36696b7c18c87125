"""Simulated truth is physical: the simulator's true values (live parameters) have ranges and descriptors like
the controller's — positive inertias, non-negative damping, bounded time constants no shorter than the
integration step — and a value outside them (1e300, zero, negative) is refused with the reason. In-process.
"""

import pytest

pytestmark = pytest.mark.offline

rclpy = pytest.importorskip("rclpy")
from rclpy.parameter import Parameter  # noqa: E402
from ros_processes import new_domain_id  # noqa: E402

from marine_adaptive_control.runs import example_registry  # noqa: E402
from marine_adaptive_control.runs.settings import read_parameter_file  # noqa: E402
from marine_adaptive_control.runs.vehicle_settings import truth_problems, truth_ranges  # noqa: E402
from marine_adaptive_control.vehicles import get  # noqa: E402


@pytest.fixture
def simulator():
    from marine_adaptive_control.ros.nodes.simulator import SimulatorNode

    made = []

    def make(name="rov_speed"):
        ctx = rclpy.context.Context()
        rclpy.init(args=["--ros-args", "--params-file", str(example_registry.get(name).config_path())], context=ctx,
                   domain_id=new_domain_id())
        node = SimulatorNode(context=ctx)
        made.append((node, ctx))
        return node

    yield make
    for node, ctx in made:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def _set(node, name, value):
    return node.set_parameters([Parameter(name, value=value)])[0]


@pytest.mark.parametrize("name, value, reason", [
    ("true_values.m", 1e300, "true_values.m: 1e+300 is outside (0, 1000] (positive)"),
    ("true_values.m", 0.0, "true_values.m: 0 is outside (0, 1000]"),
    ("true_values.d0", -0.5, "true_values.d0: -0.5 is outside (0, 1000]"),
    ("true_values.T", 1e-4, "true_values.T: 0.0001 s is shorter than the simulator's integration step 0.005 s"),
    ("true_values.T", 1e9, "true_values.T: 1e+09 is outside (0, 100] (a time constant [s])"),
])
def test_unphysical_true_values_are_refused_live_with_the_reason(simulator, name, value, reason):
    node = simulator()
    before = dict(node.params.settings.true_values)
    result = _set(node, name, value)
    assert not result.successful and reason in result.reason, result.reason
    assert dict(node.params.settings.true_values) == before


def test_a_physical_change_is_applied_and_the_descriptors_state_the_ranges(simulator):
    node = simulator()
    assert _set(node, "true_values.m", 5.0).successful
    assert node.params.settings.true_values["m"] == 5.0
    described = {d.name: d for d in node.describe_parameters(["true_values.m", "true_values.T"])}
    assert "value in (0, 1000] (positive)" in described["true_values.m"].additional_constraints
    assert "value in (0, 100] (a time constant [s])" in described["true_values.T"].additional_constraints
    assert not described["true_values.m"].read_only


def test_bluerov2_damping_may_vanish_but_not_go_negative_and_w_minus_b_takes_either_sign(simulator):
    node = simulator("bluerov2_heavy")
    assert _set(node, "true_values.dl2", 0.0).successful
    result = _set(node, "true_values.dl2", -1.0)
    assert not result.successful and "is outside [0, 10000] (non-negative)" in result.reason
    assert _set(node, "true_values.w_minus_b", -3.0).successful


@pytest.mark.parametrize("name", list(example_registry.EXAMPLES))
def test_every_shipped_plant_is_inside_its_ranges(name):
    doc = read_parameter_file(example_registry.get(name).config_path())
    veh = get(doc["vehicle"])
    truth = dict(veh.true_values)
    truth.update(doc.get("true_values", {}))
    assert truth_problems(veh, truth) == []
    assert set(truth_ranges(veh)) == set(veh.estimate_names)
