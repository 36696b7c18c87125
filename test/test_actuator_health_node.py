"""The controller node's per-actuator health on /diagnostics: an actuator whose feedback never moves while it is
commanded is reported failed (ERROR) with its estimate and uncertainty, and logged once.
"""

import pytest

pytestmark = pytest.mark.offline

rclpy = pytest.importorskip("rclpy")
from test_learning_status_node import _state, _status, make_node  # noqa: E402, F401

from marine_adaptive_control.ros import ros_bridge as bridge  # noqa: E402


def test_a_dead_actuator_is_failed_on_diagnostics_and_logged_once(make_node):  # noqa: F811
    # lockstep on the settings' schedule; the propeller's feedback stays at 0 whatever it is commanded
    node, states, diags, log = make_node("-p", "lockstep:=true", "-p", "setpoint_source:=schedule")
    h_ns = int(round(node.ctrl.h * 1e9))
    for k in range(1, 401):
        _state(node, bridge.stamp_msg(k * h_ns))
    node._publish_diagnostics()
    st = _status(diags, "actuator propeller")
    values = {kv.key: kv.value for kv in st.values}
    assert st.level == b"\x02" and st.message.startswith("failed: the actuator state does not follow"), st.message
    assert values["status"] == "failed" and float(values["following gain"]) < 0.2
    assert float(values["T_hat [s]"]) > 0 and values["T commissioned [s]"] == "1"
    warned = [t for kind, t in log.lines if kind == "warning" and t.startswith("actuator propeller")]
    assert len(warned) == 1 and "failed" in warned[0], warned
