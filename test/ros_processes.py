"""Node processes for the end-to-end tests: each in its own session, always stopped at teardown.

Also the one source of ROS_DOMAIN_IDs for every DDS test (:func:`new_domain_id`), so that tests never share
a domain, even when pytest-xdist runs them in parallel worker processes.
"""

import hashlib
import itertools
import os
import signal
import subprocess
from pathlib import Path

#: Largest ROS_DOMAIN_ID used (ids above 101 clash with the ephemeral port range on Linux).
MAX_DOMAIN_ID = 101
_WORKER = os.environ.get("PYTEST_XDIST_WORKER", "")          # 'gw0', 'gw1', ... under pytest-xdist
_WORKER_INDEX = int(_WORKER[2:]) if _WORKER.startswith("gw") and _WORKER[2:].isdigit() else 0
_WORKER_COUNT = max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1") or 1))
# The same for all workers of one run (xdist's run id), different from run to run (or from process to
# process without xdist): other test runs on the same machine most likely use other domains.
_RUN_SALT = int(hashlib.sha256((os.environ.get("PYTEST_XDIST_TESTRUNUID") or str(os.getpid())).encode())
                .hexdigest(), 16)
_domain_counter = itertools.count()


def new_domain_id():
    """A ROS_DOMAIN_ID in 1..101 that no other test of this run is using.

    Worker k of N (pytest-xdist) gets the ids ``1 + k + N*j``, so workers never share one; within a worker
    the ids go round the worker's ``101 // N`` ids from a per-run offset, so a domain is reused only after
    that many later tests (its processes are long stopped by then).
    """
    slots = MAX_DOMAIN_ID // _WORKER_COUNT
    if slots < 1:
        raise RuntimeError(f"{_WORKER_COUNT} xdist workers: more than {MAX_DOMAIN_ID}, too many for ROS domains")
    return 1 + _WORKER_INDEX + _WORKER_COUNT * ((_RUN_SALT + next(_domain_counter)) % slots)


class Processes:
    """Processes of one test group, each in its own session; all stopped at teardown."""

    def __init__(self, env, logdir, stop_timeout=5.0):
        self.env, self.logdir, self.procs = env, Path(logdir), []
        self.stop_timeout = stop_timeout

    def start(self, name, cmd, **popen_kwargs):
        log = open(self.logdir / f"{name}.log", "wb")
        proc = subprocess.Popen(cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                **popen_kwargs)
        self.procs.append((name, proc, log))
        return proc

    def stop(self, proc, sig=signal.SIGINT, timeout=None):
        """Send ``sig`` (SIGINT), then SIGKILL after ``timeout`` s (default ``stop_timeout``); return the exit code."""
        timeout = self.stop_timeout if timeout is None else timeout
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, sig)
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
            except ProcessLookupError:
                pass
        return proc.returncode

    def output(self, name):
        return (self.logdir / f"{name}.log").read_text(errors="replace")

    def stop_all(self):
        for _name, proc, log in self.procs:
            self.stop(proc, timeout=5.0)
            log.close()


def installed_or_module(name, module):
    """The command for ``name``: ``<prefix>/lib/marine_adaptive_control/<name>`` as ``ros2 run`` finds it
    through the ament index, else ``python -m module`` (a fail, not a fallback, under scripts/dev.sh,
    where the colcon install space must have it).
    """
    import sys

    import pytest

    pkg = "marine_adaptive_control"
    try:
        from ament_index_python.packages import get_package_prefix
        path = Path(get_package_prefix(pkg)) / "lib" / pkg / name
        if path.is_file():
            return [str(path)]
    except Exception:  # noqa: BLE001 - not installed through colcon
        pass
    if os.environ.get("MARINE_ADAPTIVE_CONTROL_DEV_ENV") == "1":
        pytest.fail(f"{name} is not installed in the colcon install space")
    return [sys.executable, "-m", module]
