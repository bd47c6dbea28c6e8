"""A Dask cluster on this machine for tests and benchmarks: a scheduler and workers on 127.0.0.1.

Started with the ``dask`` command beside this Python (the cluster extra),
every server bound to 127.0.0.1 only (dashboards included) on ports it picks
itself (``--port 0``; the address is read back from the scheduler file), each
worker under a nanny (which restarts a worker process that dies) with one
thread. The scheduler runs as docs/pipelines.md advises: a job whose worker
dies is retried once (``allowed-failures`` 1), counting only the jobs a worker
is running (``worker-saturation`` 1.0).

    with LoopbackCluster(folder, workers=2) as cluster:
        stepcli batch JOBS -o OUT --scheduler <cluster.address>
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

BIN = Path(sys.executable).parent
DASK = BIN / "dask"
SETTINGS = {"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1",
            "DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION": "1.0",
            "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "10s"}
WAIT_S = 180.0  # a hang guard only: every wait ends as soon as what it waits for is there


class LoopbackCluster:
    """A scheduler and ``workers`` workers, their logs and files in ``folder``; ``preload``: a
    module each worker loads (``dask worker --preload``); ``env``: more environment for them."""

    def __init__(self, folder, workers: int = 2, preload=None, env=None):
        self.folder = Path(folder)
        self.workers = workers
        self.preload = preload
        self.env = dict(os.environ, **SETTINGS, **(env or {}))
        self.processes = []
        self.client = None
        self.address = None

    def __enter__(self):
        try:
            self.start()
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc):
        self.stop()
        return False

    def start(self) -> None:
        import distributed

        scheduler_file = self.folder / "scheduler.json"
        scheduler_file.unlink(missing_ok=True)  # an earlier cluster's, whose address would be read instead
        self._spawn("scheduler", "scheduler", "--host", "127.0.0.1", "--port", "0",
                    "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(scheduler_file))
        self._wait(lambda: scheduler_file.exists() and "address" in scheduler_file.read_text(), "scheduler file")
        self.address = json.loads(scheduler_file.read_text())["address"]
        if not self.address.startswith("tcp://127.0.0.1:"):
            raise RuntimeError(f"the scheduler is not on 127.0.0.1: {self.address}")
        preload = ["--preload", str(self.preload)] if self.preload else []
        for n in range(1, self.workers + 1):
            self._spawn(f"worker{n}", "worker", "--scheduler-file", str(scheduler_file), "--host", "127.0.0.1",
                        "--dashboard-address", "127.0.0.1:0", "--nthreads", "1", "--nworkers", "1",
                        "--local-directory", str(self.folder / f"worker{n}"), *preload)
        self.client = distributed.Client(self.address, timeout=WAIT_S, set_as_default=False)
        self.ready()

    def _spawn(self, name, *args) -> None:
        with open(self.folder / f"{name}.log", "wb") as log:
            self.processes.append(subprocess.Popen([str(DASK), *args], stdout=log, stderr=log, env=self.env,
                                                   cwd=self.folder, start_new_session=True))

    def _wait(self, ready, what: str) -> None:
        deadline = time.monotonic() + WAIT_S
        while not ready():
            if time.monotonic() > deadline:
                raise TimeoutError(f"no {what} after {WAIT_S:g} s (logs in {self.folder})")
            time.sleep(0.05)

    def ready(self) -> None:
        """Wait for every worker (a killed one is restarted by its nanny) and for no task to be running."""
        if self.workers:
            self.client.wait_for_workers(self.workers, timeout=WAIT_S)
        self._wait(lambda: not any(self.client.processing().values()), "idle cluster")

    def worker_pids(self) -> list:
        """The process ids of the worker processes (the nannies' children)."""
        return sorted(self.client.run(os.getpid).values())

    def stop(self) -> None:
        """Stop every process started (each in its own session: it, its nanny's worker, nothing else)."""
        if self.client is not None:
            self.client.close()
            self.client = None
        for proc in self.processes:
            signal_group(proc, signal.SIGTERM)
        for proc in self.processes:
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                signal_group(proc, signal.SIGKILL)
                proc.wait()
        self.processes = []


def signal_group(proc, signum) -> None:
    """Send ``signum`` to the process group of ``proc`` (a session of its own), if it is still there."""
    try:
        os.killpg(proc.pid, signum)
    except ProcessLookupError:
        pass
