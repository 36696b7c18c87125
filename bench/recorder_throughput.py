#!/usr/bin/env python3
"""MCAP writer/reader throughput and the recorder node's CPU share, as JSON.

1. In-process: Ros2McapWriter (chunked, zstd, periodic fsync) writing N serialized nav_msgs/Odometry
   messages, then mcap_io.read_messages (strict: CRC-checked) reading them back, in messages/s; the
   baseline in the same command is the plain ``mcap.writer.Writer`` / ``make_reader`` on the same bytes.
2. The recorder node at the example rates (simulator 50 Hz, controller 10 Hz, wall clock) for
   ``--seconds``: its CPU time over wall time, from /proc (needs the colcon install space).

    python bench/recorder_throughput.py [--messages 50000] [--seconds 20]
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def cpu_seconds(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def throughput(n, tmp):
    from mcap.reader import make_reader
    from mcap.writer import Writer
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message

    from marine_adaptive_control.logs.mcap_io import Ros2McapWriter, read_messages, schema_text

    m = Odometry()
    m.header.frame_id = "odom"
    data = serialize_message(m)
    out = {}
    path = Path(tmp) / "ours.mcap"
    t0 = time.perf_counter()
    w = Ros2McapWriter(path, flush_period_s=0.1)
    ch = w.add_channel("/odom", "nav_msgs/msg/Odometry", [{}])
    for i in range(n):
        w.write(ch, data, i * 20_000_000)      # 50 Hz log times
    w.close()
    out["writer_msgs_per_s"] = n / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    count = sum(1 for _ in read_messages(path))
    out["reader_msgs_per_s"] = count / (time.perf_counter() - t0)
    assert count == n
    base = Path(tmp) / "plain.mcap"
    t0 = time.perf_counter()
    with open(base, "wb") as f:
        bw = Writer(f)
        bw.start("ros2", "bench")
        sid = bw.register_schema("nav_msgs/msg/Odometry", "ros2msg", schema_text("nav_msgs/msg/Odometry").encode())
        cid = bw.register_channel("/odom", "cdr", sid)
        for i in range(n):
            bw.add_message(cid, i * 20_000_000, data, i * 20_000_000)
        bw.finish()
    out["baseline_plain_mcap_writer_msgs_per_s"] = n / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    with open(base, "rb") as f:
        bcount = sum(1 for _ in make_reader(f).iter_messages())
    out["baseline_plain_mcap_reader_msgs_per_s"] = bcount / (time.perf_counter() - t0)
    out["writer_ratio_ours_over_plain"] = out["writer_msgs_per_s"] / out["baseline_plain_mcap_writer_msgs_per_s"]
    out["reader_ratio_ours_over_plain"] = out["reader_msgs_per_s"] / out["baseline_plain_mcap_reader_msgs_per_s"]
    return out


def recorder_share(seconds, tmp, domain_id):
    from marine_adaptive_control.cli.run_examples import executable
    from marine_adaptive_control.runs.settings import config_dir

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    common = ["--ros-args", "--params-file", str(config_dir() / "rov_speed.yaml")]
    procs = {n: subprocess.Popen(executable(n) + common + extra, env=env, stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL, start_new_session=True)
             for n, extra in (("simulator", []), ("controller", []),
                              ("recorder", ["-p", f"output:={tmp}/share.mcap"]))}
    try:
        time.sleep(5.0)
        c0 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
        t0 = time.monotonic()
        time.sleep(seconds)
        wall = time.monotonic() - t0
        c1 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
    finally:
        for p in procs.values():
            os.killpg(p.pid, signal.SIGINT)
        for p in procs.values():
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
    return {f"{n}_cpu_share_of_one_core": (c1[n] - c0[n]) / wall for n in procs}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=50_000)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--domain-id", type=int, default=96)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        res = {"throughput": throughput(args.messages, tmp),
               "at_example_rates": recorder_share(args.seconds, tmp, args.domain_id)}
    print(json.dumps({"benchmark": "recorder_throughput", "messages": args.messages, "results": res}, indent=2))


if __name__ == "__main__":
    main()
