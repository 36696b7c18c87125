"""The nodes' shutdown race (nodes/_common.run_node): rclpy's take_message can fail to convert a message while
a SIGINT is shutting the context down; that error is the shutdown, any other (or a context that stays up) is not.
"""

import threading

import pytest

rclpy = pytest.importorskip("rclpy")

from marine_adaptive_control.ros.nodes._common import _shutdown_under_way  # noqa: E402

pytestmark = pytest.mark.offline

RACE = RuntimeError("Unable to convert call argument '0' to Python object")


def test_take_message_error_during_a_signal_shutdown_is_the_shutdown():
    assert not rclpy.ok()
    assert _shutdown_under_way(RuntimeError("anything"))           # the context is already down
    rclpy.init()
    try:
        assert not _shutdown_under_way(RuntimeError("something else"), wait_s=0.05)   # a real error
        assert not _shutdown_under_way(RACE, wait_s=0.05)          # the context stays up: real as well
        timer = threading.Timer(0.1, rclpy.shutdown)               # the signal's shutdown, finishing later
        timer.start()
        assert _shutdown_under_way(RACE, wait_s=2.0)
        timer.join()
    finally:
        rclpy.try_shutdown()
