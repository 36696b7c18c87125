"""Node processes for the end-to-end tests: each in its own session, always stopped at teardown."""

import os
import signal
import subprocess
from pathlib import Path


class Processes:
    """Processes of one test group, each in its own session; all stopped at teardown."""

    def __init__(self, env, logdir, stop_timeout=5.0):
        self.env, self.logdir, self.procs = env, Path(logdir), []
        self.stop_timeout = stop_timeout

    def start(self, name, cmd, **popen_kwargs):
        log = open(self.logdir / f'{name}.log', 'wb')
        proc = subprocess.Popen(cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                **popen_kwargs)
        self.procs.append((name, proc, log))
        return proc

    def stop(self, proc, sig=signal.SIGINT, timeout=None):
        """Send ``sig`` (SIGINT), then SIGKILL after ``timeout`` s (default: ``stop_timeout``); returns the exit code."""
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
        return (self.logdir / f'{name}.log').read_text(errors='replace')

    def stop_all(self):
        for name, proc, log in self.procs:
            self.stop(proc, timeout=5.0)
            log.close()
