"""The launch files under launch/, loaded and run with the ROS 2 Jazzy ``launch`` / ``launch_ros`` libraries.

Every ``launch/*.launch.py`` is loaded the way ``ros2 launch marine_adaptive_control <file>`` loads it
(an ``IncludeLaunchDescription`` of the installed file, with the arguments as launch arguments) and its
description is walked with a real ``LaunchContext``: declared arguments, includes, groups, conditions
and each ``Node``'s substitutions are performed as ``launch`` performs them, and each node's final
command line (the one ``launch`` would execute) is checked: the executable, the namespace, the
parameters files (which must exist in the package share's ``config/``) and the overrides.
``test_every_launch_file_is_covered`` fails when a launch file has no entry in ``CASES``.
Two tests run launch files for real through ``launch.LaunchService`` (what ``ros2 launch`` drives):
``paper_examples.launch.py`` with an rclpy subscriber measuring u_c from both vehicles, and
``record_example.launch.py`` in simulated time, which must end by itself with a finished
MCAP file that starts at t = 0.

``launch`` and ``launch_ros`` come with a full ROS 2 install, not from PyPI: where they are not
importable (CI, the PyPI-mode venv) this module is skipped with that reason. How they were
made importable to check these files: docs/notes/campaign-measurements.md, "Launch files: how they were
checked"; ``bash scripts/launch_check.sh``
does that (the pinned Jazzy sources and their PyPI dependencies in a scratch folder) and runs this module.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.dds

PKG = "marine_adaptive_control"
REPO_ROOT = Path(__file__).resolve().parent.parent
LAUNCH_DIR = REPO_ROOT / "launch"
UNDER_DEV_SH = os.environ.get("MARINE_ADAPTIVE_CONTROL_DEV_ENV") == "1"


def _jazzy_launch_importable():
    """None if ``launch`` and ``launch_ros`` import, else why not."""
    try:
        import launch_ros  # noqa: F401

        import launch
    except ImportError as exc:
        return f"{type(exc).__name__}: {exc}"
    # Without an installed ``launch``, ``import launch`` finds this repository's launch/ folder
    # (a namespace package, no __file__) when the repository root is on sys.path.
    if getattr(launch, "__file__", None) is None or not hasattr(launch, "LaunchService"):
        return f'`launch` resolves to {list(getattr(launch, "__path__", []))}, not the ROS 2 library'
    return None


_WHY_NOT = _jazzy_launch_importable()
if _WHY_NOT is not None:
    pytest.skip(f'the ROS 2 `launch` / `launch_ros` libraries are not importable ({_WHY_NOT}); they come with a '
                'ROS 2 install (CI\'s package registries do not carry them): see '
                'docs/guides/running-over-ros.md, "Launch files", or '
                'run `bash scripts/launch_check.sh`',
                allow_module_level=True)

import rclpy  # noqa: E402
import rclpy.executors  # noqa: E402
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription, RegisterEventHandler  # noqa: E402
from launch.launch_description_sources import PythonLaunchDescriptionSource  # noqa: E402
from launch_ros.actions import Node  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from launch import LaunchContext, LaunchDescription  # noqa: E402

#: u_c messages of each vehicle the launch test waits for (a count of events; the 10 Hz period itself is
#: measured by bench/dds_loop.py), and the time allowed for them [s].
U_C_COUNT = 40
U_C_TIMEOUT_S = 60.0
STARTUP_TIMEOUT_S = 30.0
#: Simulated-time rov_speed run: 150 s simulated at about 15-30x real time here.
RECORD_TIMEOUT_S = 120.0
#: Streams of the recorded rov_speed run with a header stamp whose first sample waits for the recorder:
#: the simulator's (``simulator_wait_subscribers``) and the controller's (``controller_wait_subscribers``).
STAMPED_STREAMS = ("/rov_speed/odom", "/rov_speed/accel", "/rov_speed/joint_states",
                   "/rov_speed/estimates", "/rov_speed/controller_state", "/rov_speed/wrench")


# --- expected descriptions ----------------------------------------------------------------------------

#: Stands for the path of the node's parameters file in the package share, in expected overrides.
CONFIG_PATH = "<share>/config/<example>.yaml"

def vehicle(example, ns, sim_time=False, reference=False, setpoint_source="topics", wait=0, sim_wait=0):
    """The nodes adaptive_control.launch.py starts: {(namespace, executable): (config file, overrides)}."""
    nodes = {
        (ns, "simulator"): (f"{example}.yaml", {"lockstep": sim_time, "exit_when_done": sim_time,
                                                "lockstep_wait_subscribers": sim_wait}),
        (ns, "controller"): (f"{example}.yaml", {"use_sim_time": sim_time, "lockstep": sim_time,
                                                 "setpoint_source": setpoint_source,
                                                 "lockstep_wait_subscribers": wait}),
    }
    if reference:
        nodes[(ns, "reference_publisher")] = (f"{example}.yaml", {"use_sim_time": sim_time})
    return nodes


def recorded(example, ns, output, sim_time=False, reference=True, setpoint_source="topics"):
    nodes = vehicle(example, ns, sim_time, reference, setpoint_source, wait=1, sim_wait=1)
    nodes[(ns, "recorder")] = (f"{example}.yaml", {"output": output, "config_file": CONFIG_PATH,
                                                   "use_sim_time": sim_time,
                                                   "lockstep": sim_time, "setpoint_source": setpoint_source})
    return nodes


#: launch file -> [(arguments, expected nodes)]; every file under launch/ must be here.
CASES = {
    "adaptive_control.launch.py": [
        ({}, vehicle("rov_speed", "/rov_speed")),
        ({"example": "ship_heading", "namespace": "ship", "reference": "true"},
         vehicle("ship_heading", "/ship", reference=True)),
        ({"example": "vessel_position", "use_sim_time": "true", "setpoint_source": "schedule"},
         vehicle("vessel_position", "/vessel_position", sim_time=True, setpoint_source="schedule")),
        ({"example": "vessel_velocity"}, vehicle("vessel_velocity", "/vessel_velocity")),
    ],
    "paper_examples.launch.py": [
        ({}, {**vehicle("rov_speed", "/rov"), **vehicle("ship_heading", "/ship")}),
        ({"reference": "true"}, {**vehicle("rov_speed", "/rov", reference=True),
                                 **vehicle("ship_heading", "/ship", reference=True)}),
    ],
    "vessel_examples.launch.py": [
        ({}, {**vehicle("vessel_velocity", "/vessel_velocity"), **vehicle("vessel_position", "/vessel_position")}),
        ({"setpoint_source": "schedule"},
         {**vehicle("vessel_velocity", "/vessel_velocity", setpoint_source="schedule"),
          **vehicle("vessel_position", "/vessel_position", setpoint_source="schedule")}),
    ],
    "record_example.launch.py": [
        ({"output": "run.mcap"}, recorded("rov_speed", "/rov_speed", "run.mcap")),
        ({"example": "ship_heading", "namespace": "/ship", "use_sim_time": "true", "output": "/tmp/ship.mcap"},
         recorded("ship_heading", "/ship", "/tmp/ship.mcap", sim_time=True)),
    ],
}


# --- the walk -------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def share():
    """The installed package share (where ros2 launch finds the files), checked against the source tree."""
    try:
        from ament_index_python.packages import get_package_prefix, get_package_share_directory
        share, prefix = Path(get_package_share_directory(PKG)), Path(get_package_prefix(PKG))
    except (LookupError, ValueError) as exc:   # PackageNotFoundError is a KeyError
        reason = f"the ament index does not know {PKG} ({exc}); source install/setup.bash"
        if UNDER_DEV_SH:
            pytest.fail(reason)
        pytest.skip(reason)
    return share, prefix


def walk(path, arguments):
    """Visit the description ``ros2 launch`` builds for ``path`` with ``arguments``, without starting anything.

    Returns (declared arguments by name, nodes, event handlers): nodes as dicts with the final command
    line, namespace, executable, parameters files and the overrides the launch file passes.
    """
    context = LaunchContext()
    root = LaunchDescription([IncludeLaunchDescription(PythonLaunchDescriptionSource(str(path)),
                                                       launch_arguments=list(arguments.items()))])
    declared, nodes, handlers = {}, [], []

    def visit(entity):
        if isinstance(entity, Node):
            if entity.condition is None or entity.condition.evaluate(context):
                nodes.append(describe_node(entity, context))
            return
        if isinstance(entity, DeclareLaunchArgument):
            declared.setdefault(entity.name, entity)
        if isinstance(entity, RegisterEventHandler):
            if entity.condition is None or entity.condition.evaluate(context):
                handlers.append(entity.event_handler)
        for sub in entity.visit(context) or ():
            visit(sub)

    visit(root)
    return declared, nodes, handlers


def describe_node(node, context):
    """The command line launch would run for ``node`` (the first half of Jazzy's Node.execute), taken apart."""
    node._perform_substitutions(context)   # namespace, parameters and remappings into node.cmd
    ns = node.expanded_node_namespace
    context.extend_locals({"ros_specific_arguments": {"ns": f"__ns:={ns}"} if ns else {}})
    node.prepare(context)                  # ExecuteLocal: performs the substitutions of the command
    cmd = node.process_details["cmd"]
    files = [cmd[i + 1] for i, arg in enumerate(cmd) if arg == "--params-file"]
    overrides, configs = {}, []
    for f in files:
        content = yaml.safe_load(Path(f).read_text())
        ((_, section),) = content.items()
        if Path(f).name.startswith("launch_params_"):   # a dict of the launch file, written by launch_ros
            overrides.update(section["ros__parameters"])
            os.unlink(f)
        else:
            configs.append(Path(f))
    return {"cmd": cmd, "namespace": ns, "executable": Path(cmd[0]).name, "exe_path": Path(cmd[0]),
            "configs": configs, "overrides": overrides}


def test_every_launch_file_is_covered(share):
    sources = sorted(p.name for p in LAUNCH_DIR.glob("*.py"))
    assert sources == sorted(CASES), "each launch file needs its cases in CASES (and CASES no stale entry)"
    installed = sorted(p.name for p in (share[0] / "launch").glob("*.py"))
    assert installed == sources, "setup.py data_files must install every launch file (rebuild?)"
    for name in sources:
        assert (share[0] / "launch" / name).read_bytes() == (LAUNCH_DIR / name).read_bytes(), \
            f"installed {name} is stale: rebuild (bash scripts/dev.sh build)"


@pytest.mark.parametrize("name, arguments, expected",
                         [(n, a, e) for n, cases in CASES.items() for a, e in cases],
                         ids=[f"{n}-{i}" for n, cases in CASES.items() for i in range(len(cases))])
def test_launch_file_description(share, name, arguments, expected):
    share_dir, prefix = share
    declared, nodes, _ = walk(share_dir / "launch" / name, arguments)
    found = {(n["namespace"], n["executable"]): n for n in nodes}
    assert len(found) == len(nodes), f'two nodes with one namespace and executable: {[n["cmd"] for n in nodes]}'
    assert sorted(found) == sorted(expected)
    for key, (config, overrides) in expected.items():
        node = found[key]
        assert node["exe_path"] == prefix / "lib" / PKG / key[1], node["cmd"]
        assert node["configs"] == [share_dir / "config" / config], node["cmd"]
        assert node["configs"][0].is_file()
        overrides = {k: str(node["configs"][0]) if v == CONFIG_PATH else v for k, v in overrides.items()}
        assert node["overrides"] == overrides, key
        assert node["cmd"][1:4] == ["--ros-args", "-r", f"__ns:={key[0]}"], node["cmd"]
    assert set(arguments) <= set(declared), "every argument a case passes is declared"
    for arg in declared.values():
        assert arg.description and arg.description != "no description given", arg.name


def test_arguments_are_shown_with_descriptions(share):
    """What ``ros2 launch ... --show-args`` lists: the arguments of each file and those of its includes."""
    from launch.launch_description_sources import get_launch_description_from_python_launch_file

    for name in CASES:
        description = get_launch_description_from_python_launch_file(str(share[0] / "launch" / name))
        shown = {arg.name: arg for arg, _ in description.get_launch_arguments_with_include_launch_description_actions()}
        assert shown, name
        assert all(a.description and a.description != "no description given" for a in shown.values()), name
    vehicle_args = {"example", "params_file", "namespace", "use_sim_time", "reference", "setpoint_source",
                    "controller_wait_subscribers", "simulator_wait_subscribers"}
    one = share[0] / "launch" / "adaptive_control.launch.py"
    description = get_launch_description_from_python_launch_file(str(one))
    assert {a.name for a in description.get_launch_arguments()} == vehicle_args


@pytest.mark.parametrize("name", ["adaptive_control.launch.py", "record_example.launch.py"])
def test_examples_offered_are_the_shipped_configs(share, name):
    offered = walk(share[0] / "launch" / name, {})[0]["example"].choices
    assert offered == sorted(p.stem for p in (REPO_ROOT / "config").glob("*.yaml"))
    assert {"rov_speed", "ship_heading", "vessel_velocity", "vessel_position"} <= set(offered)


def test_simulated_time_run_ends_the_launch(share):
    _, _, handlers = walk(share[0] / "launch" / "adaptive_control.launch.py", {"use_sim_time": "true"})
    assert len(handlers) == 1 and type(handlers[0]).__name__ == "OnProcessExit"
    assert walk(share[0] / "launch" / "adaptive_control.launch.py", {})[2] == []


@pytest.mark.parametrize("arguments, message", [
    ({"example": "no_such_example"}, "Valid options are"),
    ({"use_sim_time": "yes"}, "Valid options are"),
    ({"params_file": "/nonexistent/params.yaml"}, "params_file '/nonexistent/params.yaml' is not a file"),
])
def test_bad_arguments_stop_the_launch_with_a_clear_error(share, arguments, message):
    with pytest.raises(RuntimeError, match=message):
        walk(share[0] / "launch" / "adaptive_control.launch.py", arguments)


# --- running them -----------------------------------------------------------------------------------------

#: ``ros2 launch marine_adaptive_control FILE ARGS`` (ros2launch.api.launch_a_launch_file), without ros2cli.
ROS2_LAUNCH = """
import os, sys
import launch
from ament_index_python.packages import get_package_share_directory
from launch.launch_description_sources import AnyLaunchDescriptionSource
path = os.path.join(get_package_share_directory(sys.argv[1]), 'launch', sys.argv[2])
service = launch.LaunchService(argv=sys.argv[3:])
service.include_launch_description(launch.LaunchDescription([launch.actions.IncludeLaunchDescription(
    AnyLaunchDescriptionSource(path), launch_arguments=[tuple(a.split(':=', 1)) for a in sys.argv[3:]])]))
sys.exit(service.run())
"""

@pytest.fixture
def domain_id():
    """A ROS_DOMAIN_ID in 1..101 (the range safe on Linux) of this test alone, from the one allocator all DDS
    tests share (``ros_processes.new_domain_id``: no two tests of a run get the same id, also under xdist).
    """
    from ros_processes import new_domain_id
    return new_domain_id()


class Launch:
    """``ros2 launch`` in its own session; stopped like Ctrl-C (SIGINT to the group), then SIGKILL."""

    def __init__(self, name, arguments, domain_id, log_path, cwd):
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                   PYTHONUNBUFFERED="1")
        self.log_path = log_path
        self.log = open(log_path, "wb")
        self.proc = subprocess.Popen([sys.executable, "-c", ROS2_LAUNCH, PKG, name, *arguments], env=env, cwd=cwd,
                                     stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True)

    def stop(self, timeout=15.0):
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGINT)
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                pass
            except ProcessLookupError:
                pass
        try:   # whatever is left of the group (nothing, after a clean shutdown)
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc.wait()
        self.log.close()
        return self.proc.returncode

    def output(self):
        return Path(self.log_path).read_text(errors="replace")


@pytest.fixture
def launched(share, domain_id, tmp_path):
    started = []

    def start(name, *arguments):
        started.append(Launch(name, arguments, domain_id, tmp_path / f"{name}.log", tmp_path))
        return started[-1]

    yield start
    for run in started:
        run.stop()
        print(f"----- {run.log_path.name} (domain {domain_id}) -----\n{run.output()[-6000:]}")


def test_paper_examples_bring_up_both_vehicles_publishing_u_c(launched, domain_id):
    """Both vehicles' u_c keep arriving (U_C_COUNT each, labelled by their actuator), and Ctrl-C stops every
    process cleanly.

    Not a rate: the mean rate (10 ± 0.5 Hz) held at load average 8-32 on this 2-core machine and failed
    twice at about 30 (8.62 Hz on /rov, 7.54 Hz on /ship: a starved node misses its timer's periods),
    a property of the machine's load, not of the launch; bench/dds_loop.py measures the period.
    """
    run = launched("paper_examples.launch.py")
    topics = {"/rov/u_c": "propeller", "/ship/u_c": "rudder"}
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id, args=[])
    try:
        node = rclpy.create_node("launch_probe", context=context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        received = {t: [] for t in topics}
        for topic in topics:
            node.create_subscription(Float64MultiArray, topic,
                                     lambda msg, t=topic: received[t].append((time.monotonic(), msg)), 50)
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while not all(received.values()):
            assert time.monotonic() < deadline, f"no u_c within {STARTUP_TIMEOUT_S} s: {received}"
            assert run.proc.poll() is None, "ros2 launch exited"
            executor.spin_once(timeout_sec=0.05)
        deadline = time.monotonic() + U_C_TIMEOUT_S
        while not all(len(r) >= U_C_COUNT for r in received.values()) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert run.proc.poll() is None, "ros2 launch exited"
        for topic, actuator in topics.items():
            assert len(received[topic]) >= U_C_COUNT, f"{topic}: {len(received[topic])} u_c in {U_C_TIMEOUT_S} s"
            msg = received[topic][-1][1]
            assert msg.layout.dim[0].label == actuator and len(msg.data) == 1
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    assert run.stop() == 0, "ros2 launch did not shut down cleanly on Ctrl-C"


def test_record_example_in_simulated_time_ends_with_a_finished_mcap(launched, tmp_path, share):
    """The launch ends by itself after duration_s, and the recorder has finished the run's MCAP file.

    What the launch file decides is checked: the run ends the launch, the recorder stops cleanly and
    leaves a finished, indexed file at ``output`` (relative to the launch's directory), recording the
    vehicle's namespace and ``/clock``, with run metadata saying lockstep simulated time and the share's
    config file; and, since it passes ``controller_wait_subscribers`` and ``simulator_wait_subscribers``
    1 (the first command and the first sample wait for the recorder), the file starts at t = 0 on every
    stamped stream those waits cover, on the sample grid, with every one of the duration_s · rate + 1 =
    1501 steps. Before the lockstep topics were deep (1000) and the simulator waited for its observers'
    acknowledgements before exiting, a CPU-starved recorder lost steps for good in 3 of 18 runs (load
    average 8-32 on this 2-core machine): a reliable keep-last writer repairs only what its history
    (10 samples for the simulator's state, 100 for the controller's outputs) still holds, and the
    process's unacknowledged samples die with it (the last 2 steps; every step from t = 98.6 s; mid-run
    gaps at load 34). With both, 10 of 10 runs complete (load average 5-28). The simulator's resend of
    step 0 while the controller waits for the recorder may repeat the t = 0 sample (1502 odom).
    """
    from mcap.reader import make_reader

    run = launched("record_example.launch.py", "example:=rov_speed", "use_sim_time:=true", "output:=rov.mcap")
    try:
        run.proc.wait(timeout=RECORD_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the simulated-time run did not end the launch within {RECORD_TIMEOUT_S} s")
    assert run.proc.returncode == 0
    output = run.output()
    assert "lockstep run finished: 1501 samples" in output and "shutting down launched system" in output
    assert output.count("process has finished cleanly") == 4, "recorder, simulator, controller, reference_publisher"
    mcap = tmp_path / "rov.mcap"          # relative output: the directory ros2 launch was started in
    assert mcap.is_file() and not (tmp_path / "rov.mcap.part").exists()
    with open(mcap, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "the file has no summary section (not finished)"
        counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
        (run_record,) = [m.metadata for m in reader.iter_metadata() if m.name == "marine_adaptive_control.run"]
        stamps = {}   # topic -> header stamps [ns] (the recorder's publish_time), in file order
        for _, channel, message in reader.iter_messages(topics=list(STAMPED_STREAMS)):
            stamps.setdefault(channel.topic, []).append(message.publish_time)
    print("messages per topic:", counts)
    settings = yaml.safe_load((share[0] / "config" / "rov_speed.yaml").read_text())["/**"]["ros__parameters"]
    h_ns = round(1e9 / settings["sample_rate_hz"])
    steps = {k * h_ns for k in range(round(settings["duration_s"] * settings["sample_rate_hz"]) + 1)}
    for topic in STAMPED_STREAMS:
        got = stamps.get(topic, [])
        missing = sorted(steps - set(got))
        print(f"{topic}: {len(got)} messages on {len(set(got))} of the {len(steps)} steps "
              f"({len(got) - len(set(got))} repeated stamps)" + (
                  f"; {len(missing)} missing, t = {missing[0] / 1e9:g} ... {missing[-1] / 1e9:g} s" if missing else ""))
        assert got and min(got) == 0, f"{topic}: the recording does not start at t = 0"
        assert set(got) <= steps, f"{topic}: stamps off the sample grid"
        assert not missing, f"{topic}: {len(missing)} steps lost, t = {missing[0] / 1e9:g} ... {missing[-1] / 1e9:g} s"
    for topic in ("/clock", "/rov_speed/odom", "/rov_speed/u_c", "/rov_speed/estimates"):
        assert counts.get(topic, 0) > 0, (topic, counts)
    assert counts.get("/rov_speed/reference/speed", 0) > 1, "the reference schedule was not recorded"
    assert run_record["example"] == "rov_speed" and run_record["namespace"] == "/rov_speed"
    assert (run_record["lockstep"], run_record["use_sim_time"]) == ("true", "true")
    assert run_record["config_file"] == str(share[0] / "config" / "rov_speed.yaml")
    assert "dropped 0" in output
