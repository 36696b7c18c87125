"""The main job (`run_examples`): an example end to end over DDS, one MCAP, summary from the MCAP.

Runs the installed executable exactly as `ros2 run marine_adaptive_control run_examples` would, and
checks the MCAP file with the independent reader (mcap + mcap_ros2), the set-point changes published
during the run, and the convergence summary computed from the recording.
"""

import json
import os
import subprocess
from pathlib import Path

import pytest
from ros_processes import new_domain_id

PKG = "marine_adaptive_control"


def installed(name):
    try:
        from ament_index_python.packages import get_package_prefix

        exe = Path(get_package_prefix(PKG)) / "lib" / PKG / name
    except Exception:  # noqa: BLE001
        exe = None
    if exe is None or not exe.is_file():
        if os.environ.get("MARINE_ADAPTIVE_CONTROL_DEV_ENV") == "1":
            pytest.fail(f"{name} is not installed in the colcon install space")
        pytest.skip(f"{name} not installed; run `bash scripts/dev.sh test`")
    return str(exe)


@pytest.mark.parametrize("example,ref_topic", [("rov_speed", "/rov/reference/speed"),
                                               ("ship_heading", "/ship/reference/heading")])
def test_example_end_to_end_over_dds(tmp_path, example, ref_topic):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    domain = new_domain_id()
    r = subprocess.run([installed("run_examples"), "--examples", example, "--out", str(tmp_path),
                        "--domain-id", str(domain)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    out = tmp_path / example
    mcap = out / f"{example}.mcap"
    assert mcap.is_file() and not (out / f"{example}.mcap.part").exists()

    with open(mcap, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        counts = summary.statistics.channel_message_counts
        topics = {ch.topic: ch for ch in summary.channels.values()}
        for t in ("odom", "accel", "joint_states", "u_c", "estimates"):
            ns = "/rov/" if example == "rov_speed" else "/ship/"
            assert ns + t in topics, sorted(topics)
            assert counts[topics[ns + t].id] > 1000   # 150 s at 10 Hz
        for ch in summary.channels.values():
            assert summary.schemas[ch.schema_id].encoding == "ros2msg"
            assert "offered_qos_profiles" in ch.metadata
        setpoints = [m.data for _, _, _, m in reader.iter_decoded_messages(topics=[ref_topic])]
        f.seek(0)
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert len(set(setpoints)) >= 3, setpoints           # the set-point changed during the run
    assert "marine_adaptive_control.run" in meta

    s = json.loads((out / "summary.json").read_text())
    assert s["settling_time_s"]["2%"] is not None and s["settling_time_s"]["2%"] <= 60.0, s["settling_time_s"]
    for name, val in s["final_estimates"].items():
        assert abs(val / s["true_values"][name] - 1) < 0.02, (name, val)
    for png in ("states.png", "estimates.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
