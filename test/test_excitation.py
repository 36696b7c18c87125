"""Excitation programs (core/excitation.py): their schedules, their checks, the ``reference.program`` setting, and
the set-point sources that use it (the offline runner, ``reproduce``, ``reference_publisher``).
"""

import json

import numpy as np
import pytest

from marine_adaptive_control.core.excitation import (
    CompiledProgram,
    ExcitationError,
    Sequence,
    SpeedSteps,
    Steps,
    Zigzag,
    compile_program,
    parse_program,
)
from marine_adaptive_control.runs import examples
from marine_adaptive_control.runs.overrides import apply_sets
from marine_adaptive_control.runs.settings import (
    SettingsError,
    config_dir,
    from_mapping,
    read_parameter_file,
    to_mapping,
)
from marine_adaptive_control.runs.vehicle_settings import resolve

pytestmark = pytest.mark.offline


def test_heading_steps_compile_to_the_schedule_they_name():
    p = parse_program("steps:levels=0/0.35/0/-0.35,dwell=60,repeat=true")
    assert p == Steps((0.0, 0.35, 0.0, -0.35), 60.0, repeat=True)
    assert compile_program(p, ("yaw",), [-np.pi], [np.pi]) == CompiledProgram(
        (0.0, 60.0, 120.0, 180.0), ((0.0,), (0.35,), (0.0,), (-0.35,)), 240.0)


def test_zigzag_alternates_the_heading_set_point_and_ends_on_the_center():
    p = parse_program("zigzag:amplitude=0.2,dwell=30,cycles=3,center=0.1")
    assert p == Zigzag(0.2, 30.0, cycles=3, center=0.1)
    c = compile_program(p, ("yaw",))
    assert c.times == (0.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0)
    assert np.allclose(np.ravel(c.values), [0.3, -0.1, 0.3, -0.1, 0.3, -0.1, 0.1], atol=1e-15)
    assert c.repeat_period == 0.0


def test_speed_steps_go_up_the_staircase_and_back_down():
    p = parse_program("speed_steps:top=1.5,bottom=0.3,count=4,dwell=10,repeat=true")
    assert p == SpeedSteps(1.5, 10.0, count=4, bottom=0.3, repeat=True)
    c = compile_program(p, ("surge",), [0.0], [2.0])
    assert c.times == tuple(10.0 * k for k in range(8))
    assert np.allclose(np.ravel(c.values), [0.6, 0.9, 1.2, 1.5, 1.2, 0.9, 0.6, 0.3], atol=1e-15)
    assert c.repeat_period == 80.0


def test_a_sequence_excites_each_dof_of_the_vessel_in_turn_while_the_others_hold_zero():
    text = ("sequence:surge=steps(levels=0.8/0.2,dwell=20)+sway=steps(levels=0.3/-0.3,dwell=15)"
            "+yaw=zigzag(amplitude=0.2,dwell=10,cycles=1)")
    p = parse_program(text)
    assert isinstance(p, Sequence) and [q.dof for q in p.parts] == ["surge", "sway", "yaw"]
    s = from_mapping({"vehicle": "vessel_3dof", "mode": "velocity", "reference": {
        "program": text, "lower": [-0.5, -0.5, -0.3], "upper": [1.5, 0.5, 0.3]}})
    r = resolve(s)
    assert list(r.schedule_times) == [0.0, 20.0, 40.0, 55.0, 70.0, 80.0, 90.0]
    assert np.array_equal(r.schedule_values, [[0.8, 0, 0], [0.2, 0, 0], [0, 0.3, 0], [0, -0.3, 0],
                                              [0, 0, 0.2], [0, 0, -0.2], [0, 0, 0]])
    assert r.repeat_period is None
    moving = [set(np.flatnonzero(row)) for row in r.schedule_values]
    assert moving[:2] == [{0}, {0}] and moving[2:4] == [{1}, {1}] and moving[4:6] == [{2}, {2}]


@pytest.mark.slow(seconds=10)
def test_a_sequence_moves_the_vessel_in_each_dof_in_turn(example_settings):
    """On the simulated vessel (velocity mode): in each part only that DOF's velocity follows a set-point."""
    from marine_adaptive_control.runs.assembly import run

    text = "sequence:surge=steps(levels=0.8,dwell=15)+sway=steps(levels=0.3,dwell=15)+yaw=steps(levels=0.2,dwell=15)"
    data = to_mapping(example_settings("vessel_velocity"))
    apply_sets(data, [f"reference.program={text}", "duration_s=60"])
    s = from_mapping(data)
    log = run(s)
    t, v = np.asarray(log["t"]), np.asarray(log["v"])
    for part, hi in enumerate([15.0, 30.0, 45.0]):
        end = (t > hi - 2.0) & (t <= hi)          # the end of the part: the set-point reached
        target = [0.8, 0.3, 0.2][part]
        assert np.all(np.abs(v[end, part] - target) < 0.1 * target), part
        others = [i for i in range(3) if i != part]
        assert np.all(np.abs(v[end][:, others]) < 0.1 * target), part


@pytest.mark.parametrize("text, message", [
    ("steps:levels=0/0.5,dwell=0", "dwell must be a finite number > 0"),
    ("zigzag:amplitude=-0.1,dwell=10", "amplitude must be a finite number > 0"),
    ("zigzag:amplitude=0.1,dwell=10,cycles=1.5", "cycles must be an integer"),
    ("zigzag:dwell=10", "missing amplitude"),
    ("speed_steps:top=0.2,bottom=0.5,dwell=10", "must exceed bottom"),
    ("steps:levels=/,dwell=10", "at least one level"),
    ("steps:levels=0/x,dwell=10", "is not a number"),
    ("steps:levels=1,dwell=10,hold=2", "unknown key 'hold'"),
    ("doublet:amplitude=1", "unknown program kind 'doublet'"),
    ("sequence:surge=steps(levels=1,dwell=2,repeat=true)", "cannot repeat on its own"),
    ("sequence:surge=pulse(levels=1)", "unknown kind 'pulse'"),
])
def test_malformed_programs_are_refused_with_the_reason(text, message):
    with pytest.raises(ExcitationError, match=message):
        parse_program(text)


def test_levels_beyond_the_set_point_limits_are_refused_and_on_them_accepted(example_settings):
    data = to_mapping(example_settings("rov_speed"))                   # speed set-points within [0, 2] m/s
    apply_sets(data, ["reference.program=speed_steps:top=2.0,dwell=5"])
    assert np.max(resolve(from_mapping(data)).schedule_values) == 2.0
    apply_sets(data, ["reference.program=speed_steps:top=2.01,dwell=5"])
    with pytest.raises(SettingsError, match=r"reference.program: level 2.01 of DOF surge lies outside .*\[0, 2\]"):
        resolve(from_mapping(data))
    apply_sets(data, ["reference.program=zigzag:amplitude=0.5,dwell=5"])    # −0.5 m/s: below the lower limit
    with pytest.raises(SettingsError, match="level -0.5 of DOF surge"):
        resolve(from_mapping(data))


def test_a_program_must_fit_the_vehicle_s_dofs():
    with pytest.raises(SettingsError, match="name the one the program excites"):
        resolve(from_mapping({"vehicle": "vessel_3dof", "reference": {"program": "steps:levels=0.2,dwell=5"}}))
    with pytest.raises(SettingsError, match="dof 'heave' is not one of"):
        resolve(from_mapping({"vehicle": "vessel_3dof",
                              "reference": {"program": "steps:levels=0.2,dwell=5,dof=heave"}}))
    with pytest.raises(SettingsError, match="DOF yaw lies outside .*a DOF not being excited holds 0"):
        resolve(from_mapping({"vehicle": "vessel_3dof", "reference": {
            "program": "steps:levels=0.2,dwell=5,dof=surge", "lower": [-1, -1, 0.1], "upper": [1, 1, 1]}}))


def test_a_program_and_a_schedule_in_one_file_are_refused_and_the_command_line_chooses():
    data = read_parameter_file(config_dir() / "ship_heading.yaml")
    data["reference"]["program"] = "zigzag:amplitude=0.3,dwell=10"
    with pytest.raises(SettingsError, match="give the program or a schedule, not both"):
        from_mapping(data)
    data = read_parameter_file(config_dir() / "ship_heading.yaml")
    apply_sets(data, ["reference.program=zigzag:amplitude=0.3,dwell=10"])
    assert from_mapping(data).reference.excitation == Zigzag(0.3, 10.0)
    apply_sets(data, ["reference.schedule_times=[0.0, 5.0]", "reference.schedule_values=[0.1, 0.2]"])
    s = from_mapping(data)
    assert s.reference.program == "" and list(resolve(s).schedule_values.ravel()) == [0.1, 0.2]


def test_settings_without_a_program_map_as_before(example_settings):
    s = example_settings("ship_heading")
    assert "program" not in to_mapping(s)["reference"]
    assert resolve(s).repeat_period == 40.0 and s.reference.excitation is None
    with_program = s.replace(reference=type(s.reference)(program="zigzag:amplitude=0.3,dwell=10"))
    assert to_mapping(with_program)["reference"]["program"] == "zigzag:amplitude=0.3,dwell=10"
    assert from_mapping(to_mapping(with_program)) == with_program


def test_the_offline_schedule_is_the_program_s(example_settings):
    data = to_mapping(example_settings("ship_heading"))
    apply_sets(data, ["reference.program=zigzag:amplitude=0.3,dwell=10,cycles=1,repeat=true"])
    sched = examples.make_schedule(from_mapping(data))
    assert [float(sched(t)[0]) for t in (0.0, 9.9, 10.0, 19.9, 20.0, 29.9, 30.0, 40.0)] == \
        [0.3, 0.3, -0.3, -0.3, 0.0, 0.0, 0.3, -0.3]


@pytest.mark.slow(seconds=10)
def test_reproduce_with_a_zigzag_program_converges_on_the_ship(tmp_path):
    from marine_adaptive_control.cli import reproduce as reproduce_cli

    rc = reproduce_cli.main(["--example", "ship_heading", "--set",
                             "reference.program=zigzag:amplitude=0.3490659,dwell=10,repeat=true",
                             "--out", str(tmp_path), "--no-plots", "--quiet"])
    assert rc in (0, None)
    summary = json.loads((tmp_path / "ship_heading" / "summary.json").read_text())
    assert summary["settings"]["reference"]["program"] == "zigzag:amplitude=0.3490659,dwell=10,repeat=true"
    truth = summary["true_values"]
    final = summary["final_estimates"]
    for name, true in truth.items():
        assert abs(final[name] - true) <= 0.02 * abs(true), name


def test_reference_publisher_publishes_the_program(tmp_path):
    """In-process: the node's set-point source is the program's schedule, sent on reference/heading."""
    rclpy = pytest.importorskip("rclpy")
    import yaml
    from ros_processes import new_domain_id

    from marine_adaptive_control.ros.nodes.reference_publisher import ReferencePublisherNode
    from marine_adaptive_control.ros.ros_bridge import SETPOINT_TOPICS

    data = read_parameter_file(config_dir() / "ship_heading.yaml")
    apply_sets(data, ["reference.program=zigzag:amplitude=0.3,dwell=10,cycles=1"])
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({"/**": {"ros__parameters": data}}))
    ctx = rclpy.context.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(params)], context=ctx, domain_id=new_domain_id())
    try:
        node = ReferencePublisherNode(context=ctx)
        sent = []
        ((_, topic, pub),) = node.channels
        assert topic == "reference/heading"
        pub.publish = sent.append
        node._tick()                                   # t ≈ 0: +A
        node.start -= 15.0                             # the node's time origin 15 s back: the second level, −A
        node._tick()
        node.start -= 10.0                             # 25 s: the center, where the program ends
        node._tick()
        node._tick()                                   # no change: nothing more
        to_ros = SETPOINT_TOPICS[topic].to_ros
        assert [m.data for m in sent] == pytest.approx([to_ros(0.3), to_ros(-0.3), to_ros(0.0)], abs=1e-12)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
