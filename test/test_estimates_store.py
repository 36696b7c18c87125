"""Saved estimates (estimates_store.py): atomic save, checked load, refusal of unusable paths."""

import json
import os

import pytest

from marine_adaptive_control.logs import estimates_store as store

pytestmark = pytest.mark.offline

NAMES = ["m", "d0", "T"]


def test_save_then_load_round_trip_and_nothing_else_left(tmp_path):
    path = tmp_path / "est.json"
    store.save(str(path), "rov_surge", NAMES, [2.5, 0.75, 0.9], 12)
    assert json.loads(path.read_text()) == {"vehicle": "rov_surge", "estimates": {"m": 2.5, "d0": 0.75, "T": 0.9},
                                            "steps": 12}
    assert store.load(str(path), "rov_surge", NAMES) == [2.5, 0.75, 0.9]
    assert sorted(os.listdir(tmp_path)) == ["est.json"]


def test_a_directory_is_refused_before_the_run_and_a_failed_save_leaves_no_tmp(tmp_path):
    d = tmp_path / "dir"
    d.mkdir()
    with pytest.raises(store.StoreError, match="is a directory"):
        store.check_path(str(d))
    with pytest.raises(store.StoreError, match="does not exist"):
        store.check_path(str(tmp_path / "no" / "est.json"))
    store.check_path(str(tmp_path / "est.json"))          # a new file in an existing directory is fine
    with pytest.raises(OSError):
        store.save(str(d), "rov_surge", NAMES, [1.0, 1.0, 1.0], 1)     # os.replace onto a directory
    assert sorted(os.listdir(tmp_path)) == ["dir"] and os.listdir(d) == []


@pytest.mark.parametrize("content, match", [
    ('{"vehicle": "nomoto_ship", "estimates": {}}', "saved for vehicle 'nomoto_ship'"),
    ('{"vehicle": "rov_surge", "estimates": {"m": 1.0}}', "KeyError"),
    ('{"vehicle": "rov_surge", "estimates": {"m": 1.0, "d0": "x", "T": 1.0}}', "ValueError"),
    ('{"vehicle": "rov_surge", "estimates": {"m": 1.0, "d0": NaN, "T": 1.0}}', "non-finite"),
    ("[1, 2]", "saved for vehicle None"),
    ("not json", "JSONDecodeError"),
])
def test_unusable_files_are_refused_with_the_reason(tmp_path, content, match):
    path = tmp_path / "est.json"
    path.write_text(content)
    with pytest.raises(store.StoreError, match=match):
        store.load(str(path), "rov_surge", NAMES)


def test_a_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        store.load(str(tmp_path / "none.json"), "rov_surge", NAMES)


def test_learning_state_round_trip_and_a_file_without_it(tmp_path):
    path = tmp_path / "est.json"
    store.save(str(path), "nomoto_ship", ["m", "d", "T"], [4.0, 1.0, 1.0], 7,
               learning={"adaptation_time_s": 123.4, "log_T_variance": [2.5e-4]})
    assert store.load_learning(str(path), "nomoto_ship") == {"adaptation_time_s": 123.4, "log_T_variance": [2.5e-4]}
    store.save(str(path), "nomoto_ship", ["m", "d", "T"], [4.0, 1.0, 1.0], 7)
    assert store.load_learning(str(path), "nomoto_ship") == {}
    with pytest.raises(FileNotFoundError):
        store.load_learning(str(tmp_path / "none.json"), "nomoto_ship")


@pytest.mark.parametrize("learning, match", [
    ('{"adaptation_time_s": -1}', "adaptation_time_s must be finite, >= 0 and <= 3.156e[+]08 s"),
    ('{"adaptation_time_s": NaN}', "adaptation_time_s must be finite"),
    ('{"adaptation_time_s": Infinity}', "adaptation_time_s must be finite"),
    ('{"adaptation_time_s": 1e300}', "adaptation_time_s must be finite, >= 0 and <= 3.156e[+]08 s [(]ten years[)], "
                                     "got 1e[+]300"),
    ('{"adaptation_time_s": "5"}', "adaptation_time_s must hold numbers, got '5'"),
    ('{"adaptation_time_s": true}', "adaptation_time_s must hold numbers, got True"),
    ('{"adaptation_time_s": [5]}', "adaptation_time_s must hold numbers"),
    ('{"log_T_variance": [0.0]}', "log_T_variance must be finite and > 0"),
    ('{"log_T_variance": [-1e-3]}', "log_T_variance must be finite and > 0"),
    ('{"log_T_variance": [NaN]}', "log_T_variance must be finite and > 0"),
    ('{"log_T_variance": "123"}', "log_T_variance must be a non-empty list, got '123'"),
    ('{"log_T_variance": 1e-3}', "log_T_variance must be a non-empty list"),
    ('{"log_T_variance": []}', "log_T_variance must be a non-empty list"),
    ('{"log_T_variance": {"a": 1}}', "log_T_variance must be a non-empty list"),
    ('{"log_T_variance": [[1e-3]]}', "log_T_variance must hold numbers"),
    ('{"log_T_variance": ["1e-3"]}', "log_T_variance must hold numbers"),
    ("[1]", "learning: expected an object"),
])
def test_a_bad_learning_state_is_refused_with_the_reason(tmp_path, learning, match):
    path = tmp_path / "est.json"
    path.write_text('{"vehicle": "rov_surge", "estimates": {"m": 1, "d0": 1, "T": 1}, "steps": 1, '
                    f'"learning": {learning}}}')
    assert store.load(str(path), "rov_surge", NAMES) == [1.0, 1.0, 1.0]     # the estimates stay usable
    with pytest.raises(store.StoreError, match=match):
        store.load_learning(str(path), "rov_surge")


def _in_thread(fn, timeout_s=5.0):
    """fn() in a daemon thread: (finished within timeout_s, its exception or None)."""
    import threading

    out = {}

    def run():
        try:
            fn()
        except BaseException as exc:   # noqa: BLE001 - reported to the test
            out["exc"] = exc

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(timeout_s)
    return not t.is_alive(), out.get("exc")


def test_the_longest_adaptation_time_and_a_tiny_variance_pass_the_reader(tmp_path):
    """The reader's bounds are physical, not the controller's: ten years of adapting and a variance of 1e-300 are
    read (the controller refuses the variance against its identifier, see the test below).
    """
    from marine_adaptive_control.core.controller import MAX_ADAPTATION_TIME_S

    path = tmp_path / "est.json"
    store.save(str(path), "nomoto_ship", ["m", "d", "T"], [4.0, 1.0, 1.0], 7,
               learning={"adaptation_time_s": MAX_ADAPTATION_TIME_S, "log_T_variance": [1e-300]})
    assert store.load_learning(str(path), "nomoto_ship") == {"adaptation_time_s": MAX_ADAPTATION_TIME_S,
                                                             "log_T_variance": [1e-300]}
    assert MAX_ADAPTATION_TIME_S == pytest.approx(10 * 365.25 * 86400)


def _ship_controller(sensors="typical"):
    from marine_adaptive_control.runs import assembly
    from marine_adaptive_control.runs.settings import config_dir, load_yaml

    s = load_yaml(config_dir() / "ship_heading.yaml")
    return assembly.make_controller(s, config=assembly.estimator_config(s.vehicle, s.mode, sensors))


@pytest.mark.parametrize("learning, match", [
    ({"adaptation_time_s": 1e300, "log_T_variance": [1e-300]}, "adaptation_time_s must be finite, ≥ 0 and ≤"),
    ({"adaptation_time_s": 100.0, "log_T_variance": [1e-300]}, "at least what 100 s of adapting can reach"),
    ({"adaptation_time_s": float("nan")}, "adaptation_time_s must be finite"),
    ({"adaptation_time_s": float("inf")}, "adaptation_time_s must be finite"),
    ({"adaptation_time_s": -1.0}, "adaptation_time_s must be finite, ≥ 0"),
    ({"adaptation_time_s": True}, "adaptation_time_s: expected numbers"),
    ({"adaptation_time_s": 10.0, "log_T_variance": [2.0]}, "at most the identifier's prior 1"),
    ({"adaptation_time_s": 10.0, "log_T_variance": [float("inf")]}, "finite values > 0"),
    ({"adaptation_time_s": 10.0, "log_T_variance": [-1e-3]}, "finite values > 0"),
    ({"adaptation_time_s": 10.0, "log_T_variance": [1e-3, 1e-3]}, "a list of 1 values"),
    ({"adaptation_time_s": 10.0, "log_T_variance": 1e-3}, "a list of 1 values"),
    ({"adaptation_time_s": 10.0, "log_T_variance": "x"}, "a list of 1 values"),
    ({"adaptation_time_s": 10.0, "log_T_variance": ["1e-3"]}, "expected numbers"),
])
def test_the_controller_refuses_a_learning_state_it_could_not_have_reached_and_changes_nothing(learning, match):
    """restore_learning: t_a within [0, ten years]; P one per actuator, at most the identifier's prior and at least
    the floor t_a of adapting allows. A refused state leaves t_a and the identifier's start as they were (before,
    t_a was applied even when the variance was then refused).
    """
    from marine_adaptive_control.core.errors import GainError

    c = _ship_controller()
    assert c.time_constant_identifier is not None
    with pytest.raises(GainError, match=match):
        c.restore_learning(learning)
    assert c.adaptation_time == 0.0 and c._identifier_variance is None


def test_a_learning_state_a_real_run_reached_is_accepted_and_its_floor_is_far_below_it():
    """A 300 s typical ship run's own state is restored; the floor its t_a allows lies orders of magnitude below
    the variance it reached, and a variance at the floor passes while one just below it is refused.
    """
    from marine_adaptive_control.core.errors import GainError
    from marine_adaptive_control.runs import examples
    from marine_adaptive_control.runs.settings import config_dir, load_yaml

    s = load_yaml(config_dir() / "ship_heading.yaml").replace(duration_s=300.0)
    seen = []
    examples.run(s, sensors="typical", controller_hook=seen.append)
    saved = seen[0].learning_state()
    c = _ship_controller()
    c.restore_learning(saved)
    assert c.adaptation_time == saved["adaptation_time_s"] and list(c._identifier_variance) == saved["log_T_variance"]
    t = saved["adaptation_time_s"]
    floor = float(c.time_constant_identifier.variance_floor(t / c.h + 2.0, c.limits.upper - c.limits.lower)[0])
    assert 0.0 < floor < 1e-3 * saved["log_T_variance"][0], (floor, saved)
    _ship_controller().restore_learning({"adaptation_time_s": t, "log_T_variance": [floor]})
    with pytest.raises(GainError, match="at least what"):
        _ship_controller().restore_learning({"adaptation_time_s": t, "log_T_variance": [floor * 0.999]})
    # without an identifier (ideal sensors) the variance is not used: only its shape and sign are checked
    _ship_controller("ideal").restore_learning({"adaptation_time_s": t, "log_T_variance": [1e-300]})


def test_the_variance_floor_follows_the_information_bound():
    """variance_floor: 1/P ≤ 1/P_max + (2Δu)²/R · λ(1 − λᵏ)/(1 − λ) (λ = 1: k (2Δu)²/R); no floor for an unbounded
    actuator.
    """
    import math

    from marine_adaptive_control.core.actuator_identifier import ActuatorIdentifier

    R, du = 1e-4, 2.0
    forget = ActuatorIdentifier(R, forgetting=0.99, prior_variance=0.5)
    for k in (0, 1, 10, 1e6):
        expected = 1.0 / (2.0 + (2 * du) ** 2 / R * 0.99 * (1 - 0.99 ** k) / 0.01)
        assert forget.variance_floor(k, [du]) == pytest.approx([expected], rel=1e-12)
    keep = ActuatorIdentifier(R, forgetting=1.0, prior_variance=0.5)
    assert keep.variance_floor(1e3, [du]) == pytest.approx([1.0 / (2.0 + 1e3 * (2 * du) ** 2 / R)], rel=1e-12)
    assert list(keep.variance_floor(1e3, [math.inf])) == [0.0]


def test_a_fifo_is_refused_at_once_not_waited_on(tmp_path):
    """A state file that is a FIFO: before, the reader blocked for good (no writer ever comes)."""
    fifo = tmp_path / "est.json"
    os.mkfifo(fifo)
    try:
        for read in (lambda: store.load(str(fifo), "rov_surge", NAMES),
                     lambda: store.read(str(fifo), "rov_surge", NAMES)):
            finished, exc = _in_thread(read)
            assert finished, "the read blocked on the FIFO"
            assert isinstance(exc, store.StoreError) and "is a FIFO, not a regular file" in str(exc)
    finally:
        try:   # a blocked reader of a failing run is released (a writer that opens and closes)
            os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        except OSError:
            pass


def test_an_oversized_file_is_refused_before_it_is_read(tmp_path):
    """64 MB (sparse): refused by its size, without reading it (before: parsed whole, 1.54 GB for 300 MB)."""
    import time
    import tracemalloc

    big = tmp_path / "est.json"
    with open(big, "wb") as f:
        f.truncate(64 << 20)
    tracemalloc.start()
    t0 = time.monotonic()
    with pytest.raises(store.StoreError, match=r"has 67108864 bytes, more than a state file can have"):
        store.load(str(big), "rov_surge", NAMES)
    elapsed = time.monotonic() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 1 << 20 and elapsed < 1.0, (peak, elapsed)
    assert store.MAX_FILE_BYTES >= 100 * len(json.dumps({"vehicle": "bluerov2_heavy", "estimates": {
        f"name{i}": 1.2345678901234567e-05 for i in range(40)}, "learning": {"log_T_variance": [1e-4] * 8}}))


def test_read_once_serves_the_estimates_and_the_learning_state(tmp_path, monkeypatch):
    path = tmp_path / "est.json"
    store.save(str(path), "nomoto_ship", ["m", "d", "T"], [4.0, 1.0, 1.0], 7,
               learning={"adaptation_time_s": 12.5, "log_T_variance": [2.5e-4]})
    opened = []
    real_open, real_os_open = open, os.open
    monkeypatch.setattr("builtins.open", lambda p, *a, **k: (opened.append(str(p)), real_open(p, *a, **k))[1])
    monkeypatch.setattr(os, "open", lambda p, *a, **k: (opened.append(str(p)), real_os_open(p, *a, **k))[1])
    saved = store.read(str(path), "nomoto_ship", ["m", "d", "T"])
    assert opened == [str(path)]
    assert saved.values == [4.0, 1.0, 1.0] and saved.learning == {"adaptation_time_s": 12.5,
                                                                  "log_T_variance": [2.5e-4]}
    path.write_text(json.dumps({"vehicle": "nomoto_ship", "estimates": {"m": 4.0, "d": 1.0, "T": 1.0},
                                "learning": {"adaptation_time_s": -1.0}}))
    bad = store.read(str(path), "nomoto_ship", ["m", "d", "T"])
    assert bad.values == [4.0, 1.0, 1.0] and bad.learning == {} and "adaptation_time_s" in bad.learning_error


def test_controller_reads_its_state_file_once_and_starts_without_a_fifo(tmp_path, monkeypatch, capfd):
    """In-process controller with resume: one open of the state file; a FIFO: a clear warning, the run starts
    from initial_estimates (before: blocked for good at start).
    """
    rclpy = pytest.importorskip("rclpy")
    from ros_processes import new_domain_id

    from marine_adaptive_control.ros.nodes.controller import ControllerNode
    from marine_adaptive_control.runs.settings import config_dir

    path = tmp_path / "est.json"
    store.save(str(path), "nomoto_ship", ["m", "d", "T"], [3.0, 1.5, 2.0], 7)
    opened = []
    real_open, real_os_open = open, os.open

    def counting(real):
        def wrapped(p, *a, **k):
            if str(p) == str(path):
                opened.append(str(p))
            return real(p, *a, **k)
        return wrapped

    monkeypatch.setattr("builtins.open", counting(real_open))
    monkeypatch.setattr(os, "open", counting(real_os_open))

    def node_with(state_file):
        ctx = rclpy.context.Context()
        rclpy.init(args=["--ros-args", "--params-file", str(config_dir() / "ship_heading.yaml"), "-p",
                         f"state_file:={state_file}", "-p", "resume:=true"], context=ctx, domain_id=new_domain_id())
        return ctx, ControllerNode(context=ctx)

    ctx, node = node_with(path)
    try:
        assert list(node.ctrl.theta_hat) + list(node.ctrl.T_hat) == [3.0, 1.5, 2.0]
        assert opened == [str(path)]
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    monkeypatch.undo()
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    made = {}

    def start():
        made["ctx"], made["node"] = node_with(fifo)

    try:
        finished, exc = _in_thread(start, timeout_s=20.0)
        assert finished, "the controller blocked at start on a FIFO state file"
        assert exc is None, exc
        assert list(made["node"].ctrl.T_hat) != [2.0]          # the initial estimates
        err = capfd.readouterr().err
        assert "resume: ignoring" in err and "is a FIFO, not a regular file" in err, err[-2000:]
        assert "starting from initial_estimates" in err
    finally:
        try:
            os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        except OSError:
            pass
        if "node" in made:
            made["node"].destroy_node()
            rclpy.shutdown(context=made["ctx"])


def test_the_controller_node_ignores_an_out_of_range_learning_state_with_the_reason(tmp_path, capfd):
    """In-process controller (ship, typical sensors: an actuator identifier) resuming from a file with t_a 1e300 and
    P 1e-300: the estimates are used, the learning state is refused with the reason in one warning.
    """
    rclpy = pytest.importorskip("rclpy")
    from ros_processes import new_domain_id

    from marine_adaptive_control.ros.nodes.controller import ControllerNode
    from marine_adaptive_control.runs.settings import config_dir

    cases = [({"adaptation_time_s": 1e300, "log_T_variance": [1e-300]}, "adaptation_time_s must be finite, >= 0"),
             ({"adaptation_time_s": 100.0, "log_T_variance": [1e-300]}, "at least what 100 s of adapting can reach")]
    for learning, reason in cases:
        path = tmp_path / "est.json"
        path.write_text(json.dumps({"vehicle": "nomoto_ship", "estimates": {"m": 3.0, "d": 1.5, "T": 2.0}, "steps": 7,
                                    "learning": learning}))
        ctx = rclpy.context.Context()
        rclpy.init(args=["--ros-args", "--params-file", str(config_dir() / "ship_heading.yaml"), "-p",
                         f"state_file:={path}", "-p", "resume:=true", "-p", "sensors:=typical"], context=ctx,
                   domain_id=new_domain_id())
        try:
            node = ControllerNode(context=ctx)
            try:
                assert list(node.ctrl.theta_hat) + list(node.ctrl.T_hat) == [3.0, 1.5, 2.0]
                assert node.ctrl.time_constant_identifier is not None
                assert node.ctrl.adaptation_time == 0.0 and node.ctrl._identifier_variance is None
            finally:
                node.destroy_node()
        finally:
            rclpy.shutdown(context=ctx)
        err = capfd.readouterr().err
        lines = [x for x in err.splitlines() if "resume: ignoring the learning state" in x]
        assert len(lines) == 1 and reason in lines[0], err[-2000:]
