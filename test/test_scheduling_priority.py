"""The nodes' ``scheduling_priority``: elevated puts every thread of the process under SCHED_RR, a refusal is one
warning and changes nothing. Real system calls: each case runs in a forked child (so this process keeps its
priority), and the refusal is a real one (the child drops root first); a machine that does not permit the elevation
skips the elevation case and says so.
"""

import os
import threading

import pytest

from marine_adaptive_control.ros.nodes import _common

pytestmark = pytest.mark.offline

NOBODY = 65534


def _in_child(fn):
    """fn() in a forked child; its return value (a short string) or 'raised <type>: <message>'."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:   # the child: never returns into pytest
        os.close(r)
        try:
            out = str(fn())
        except BaseException as exc:   # noqa: BLE001 - reported to the parent
            out = f"raised {type(exc).__name__}: {exc}"
        os.write(w, out.encode()[:4000])
        os._exit(0)
    os.close(w)
    chunks = []
    while True:
        b = os.read(r, 4096)
        if not b:
            break
        chunks.append(b)
    os.close(r)
    os.waitpid(pid, 0)
    return b"".join(chunks).decode()


def _policy_of_every_thread():
    """Distinct (policy, real-time priority) of this process's threads."""
    return sorted({(os.sched_getscheduler(t), os.sched_getparam(t).sched_priority) for t in _common._thread_ids()})


def _with_a_thread(fn):
    """fn() while a second thread, started before, runs (a DDS thread started before the parameter is read)."""
    stop = threading.Event()
    t = threading.Thread(target=stop.wait, daemon=True)
    t.start()
    try:
        return fn()
    finally:
        stop.set()
        t.join()


def test_elevated_sets_every_thread_of_the_process():
    def elevate():
        def go():
            before = _policy_of_every_thread()
            got = _common.set_process_round_robin(7)
            later = threading.Thread(target=lambda: None)     # a thread started afterwards inherits it
            later.start()
            later.join()
            return repr((before, got, _policy_of_every_thread()))
        return _with_a_thread(go)

    out = _in_child(elevate)
    if out.startswith("raised PermissionError"):
        pytest.skip(f"this machine does not permit SCHED_RR ({out}); the refusal is tested below")
    before, got, after = eval(out)   # noqa: S307 - our own repr
    assert before == [(os.SCHED_OTHER, 0)] and got["previous"] == "SCHED_OTHER"
    assert got["threads"] >= 2 and after == [(os.SCHED_RR, 7)], out


class _Logger:
    def __init__(self):
        self.lines = []

    def warning(self, text):
        self.lines.append(("warning", text))

    def info(self, text):
        self.lines.append(("info", text))


class _Node:
    """What apply_scheduling_priority uses of a node: its logger."""

    def __init__(self):
        self.logger = _Logger()

    def get_logger(self):
        return self.logger


@pytest.mark.skipif(os.geteuid() != 0, reason="the refusal is made real by dropping root; not root here")
def test_a_refused_elevation_is_one_warning_and_changes_nothing():
    def refused():
        os.setgid(NOBODY)
        os.setuid(NOBODY)     # no CAP_SYS_NICE any more; RLIMIT_RTPRIO 0 lets nobody use a real-time policy
        before = _policy_of_every_thread()
        node = _Node()
        elevated = _with_a_thread(lambda: _common.apply_scheduling_priority(node, "elevated", 7))
        return repr((elevated, before, _policy_of_every_thread(), node.logger.lines))

    import resource

    if resource.getrlimit(resource.RLIMIT_RTPRIO)[0] >= 7:
        pytest.skip("RLIMIT_RTPRIO here lets any user run SCHED_RR at 7: no refusal to make")
    elevated, before, after, lines = eval(_in_child(refused))   # noqa: S307 - our own repr
    assert elevated is False and before == after == [(os.SCHED_OTHER, 0)]
    assert len(lines) == 1 and lines[0][0] == "warning", lines
    assert "refused SCHED_RR priority 7" in lines[0][1] and "CAP_SYS_NICE" in lines[0][1]
    assert "running at the priority the process was started with (SCHED_OTHER, nice" in lines[0][1]


def test_default_changes_nothing_and_says_nothing():
    node = _Node()
    before = _policy_of_every_thread()
    assert _common.apply_scheduling_priority(node, "default", 7) is False
    assert node.logger.lines == [] and _policy_of_every_thread() == before


def test_the_controller_node_elevates_itself_and_says_so(capfd):
    """In-process controller with ``scheduling_priority:=elevated``: every thread of the process (rclpy's and the
    middleware's, started before the parameter is read) under SCHED_RR at ``scheduling_rt_priority``, and one info
    line. This process's threads are put back afterwards.
    """
    rclpy = pytest.importorskip("rclpy")
    from ros_processes import new_domain_id

    from marine_adaptive_control.ros.nodes.controller import ControllerNode
    from marine_adaptive_control.runs.settings import config_dir

    main_before = (os.sched_getscheduler(0), os.sched_getparam(0))
    before = {t: (os.sched_getscheduler(t), os.sched_getparam(t)) for t in _common._thread_ids()}
    ctx = rclpy.context.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(config_dir() / "rov_speed.yaml"), "-p",
                     "scheduling_priority:=elevated", "-p", "scheduling_rt_priority:=3"], context=ctx,
               domain_id=new_domain_id())
    try:
        node = ControllerNode(context=ctx)
        try:
            after = _policy_of_every_thread()
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
        for t in _common._thread_ids():   # threads started meanwhile inherited the elevated policy
            try:
                os.sched_setscheduler(t, *before.get(t, main_before))
            except OSError:
                pass
    err = capfd.readouterr().err
    assert _policy_of_every_thread() == [(os.SCHED_OTHER, 0)]
    if "refused SCHED_RR priority 3" in err:
        pytest.skip("this machine does not permit SCHED_RR: the node said so and ran on")
    assert after == [(os.SCHED_RR, 3)], after
    lines = [x for x in err.splitlines() if "scheduling_priority elevated" in x]
    assert len(lines) == 1 and "SCHED_RR priority 3 (was SCHED_OTHER)" in lines[0], err[-2000:]
