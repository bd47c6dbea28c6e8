"""stepcli batch --scheduler: jobs on a real Dask cluster, a scheduler and two workers started here.

The cluster listens on 127.0.0.1 only (its dashboards too), on ports it
picks itself (``--port 0``, the address read from its scheduler file). Its
scheduler retries a job whose worker dies once (``allowed-failures`` 1) and
counts only the jobs a worker is running when it dies (``worker-saturation``
1.0), as docs/pipelines.md advises. Outputs must be byte-identical to a
local run's; a worker killed half way and a Ctrl-C must lose no finished job
and leave no partial file, and ``--resume`` must finish the rest. The workers
load tests/cluster_preload.py, which adds jobs that kill their worker or take
longer (by their output's name). Without the cluster extra the tests skip.
"""

import importlib.util
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from stepcli import io
from stepcli.cli import main

from .conftest import MOCAP, ROOT, SAMPLES, timeless
from .test_determinism import write_jobs
from .test_output_faults import wait_for

HAVE_DASK = importlib.util.find_spec("distributed") is not None
needs_dask = pytest.mark.skipif(not HAVE_DASK, reason="the cluster extra is not installed "
                                "(make cluster, or pip install 'stepcli[cluster]')")
BIN = Path(sys.executable).parent
CLIPS = ROOT / "examples" / "clips"
WAIT_S = 180  # a hang guard only, as wait_for's: nothing is asserted about time
DASK_ENV = {"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1",
            "DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION": "1.0",
            "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "10s"}


class Cluster:
    """A Dask scheduler and two workers (nannies, one thread each) on 127.0.0.1, and a client to watch them."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.attempts = folder / "attempts.txt"
        self.env = dict(os.environ, **DASK_ENV, STEPCLI_TEST_ATTEMPTS=str(self.attempts))
        self.processes = []
        self.client = None

    def start(self):
        import distributed

        scheduler_file = self.folder / "scheduler.json"
        self._spawn("scheduler", "scheduler", "--host", "127.0.0.1", "--port", "0",
                    "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(scheduler_file))
        wait_for(lambda: scheduler_file.exists() and "address" in scheduler_file.read_text(), "scheduler file")
        self.address = json.loads(scheduler_file.read_text())["address"]
        assert self.address.startswith("tcp://127.0.0.1:"), self.address
        for n in (1, 2):
            self._spawn(f"worker{n}", "worker", "--scheduler-file", str(scheduler_file), "--host", "127.0.0.1",
                        "--dashboard-address", "127.0.0.1:0", "--nthreads", "1", "--nworkers", "1",
                        "--local-directory", str(self.folder / f"worker{n}"),
                        "--preload", str(Path(__file__).with_name("cluster_preload.py")))
        self.client = distributed.Client(self.address, timeout=WAIT_S, set_as_default=False)
        self.ready()

    def _spawn(self, name, *args):
        log = open(self.folder / f"{name}.log", "wb")
        self.processes.append(subprocess.Popen([str(BIN / "dask"), *args], stdout=log, stderr=log, env=self.env,
                                               cwd=self.folder, start_new_session=True))
        log.close()

    def ready(self):
        """Wait for both workers (a killed one is restarted by its nanny) and for no task to be running."""
        self.client.wait_for_workers(2, timeout=WAIT_S)
        wait_for(lambda: not any(self.client.processing().values()), "idle cluster")

    def worker_pids(self) -> list:
        return sorted(self.client.run(os.getpid).values())

    def stop(self):
        if self.client is not None:
            self.client.close()
        for proc in self.processes:
            with_group(proc, signal.SIGTERM)
        for proc in self.processes:
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                with_group(proc, signal.SIGKILL)
                proc.wait()


def with_group(proc, signum):
    try:
        os.killpg(proc.pid, signum)  # its own session: the process, its nanny's worker and nothing else
    except ProcessLookupError:
        pass


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    if not HAVE_DASK:
        pytest.skip("the cluster extra is not installed (make cluster, or pip install 'stepcli[cluster]')")
    if not (BIN / "dask").exists():
        pytest.skip(f"no dask command beside {sys.executable}")
    running = Cluster(tmp_path_factory.mktemp("cluster"))
    try:
        running.start()
        yield running
    finally:
        running.stop()


def stepcli(*args, **kwargs):
    return subprocess.run([str(BIN / "stepcli"), *map(str, args)], capture_output=True, text=True,
                          timeout=WAIT_S, **kwargs)


def files(folder: Path) -> dict:
    """Every file under ``folder``: relative path -> bytes (the manifest: its lines without times)."""
    return {str(p.relative_to(folder)): timeless(p) if p.name == "manifest.jsonl" else p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def statuses(manifest: Path) -> dict:
    return {Path(e["outputs"][0]).name: e["status"] for e in map(json.loads, manifest.read_text().splitlines())}


SAMPLE_JOBS = [
    {"a": SAMPLES / "cmu_131_01_start.bvh", "b": SAMPLES / "cmu_131_01_end.bvh", "output": "cmu.bvh",
     "report": "cmu.json"},
    {"a": SAMPLES / "cmu_131_01_start.bvh", "b": SAMPLES / "cmu_131_01_end.bvh", "output": "sub/cmu-db.bvh",
     "report": "sub/cmu-db.json", "db": "bundled", "duration": "0.9"},
    {"a": SAMPLES / "reactidle_000_a.bvh", "b": SAMPLES / "reactidle_000_b.bvh", "output": "reactidle.bvh",
     "report": "reactidle.json", "method": "blend", "concat": "true"},
    {"a": CLIPS / "131_03_end.bvh", "b": CLIPS / "131_01_start.bvh", "output": "steps.bvh", "report": "steps.json",
     "foot": "-1.5,60", "model": "paper"},
    {"a": SAMPLES / "missing.bvh", "b": SAMPLES / "cmu_131_01_end.bvh", "output": "fails.bvh"},
]
CAPTURE_JOBS = [
    {"a": MOCAP / "lafan1/pushAndFall1_subject4_stand.bvh", "b": MOCAP / "lafan1/pushAndFall1_subject4_stand.bvh",
     "from_frame": "40", "to_frame": "200", "output": "lafan1.bvh", "report": "lafan1.json", "db": "bundled"},
    {"a": MOCAP / "bandai/dataset-1_guide_active_001.bvh", "b": MOCAP / "bandai/dataset-1_guide_active_001.bvh",
     "from_frame": "0", "to_frame": "-1", "stepping_foot": "right", "output": "bandai.bvh", "report": "bandai.json"},
    {"a": MOCAP / "reactidle/000_genuine.bvh", "b": MOCAP / "reactidle/000_genuine.bvh", "from_frame": "100",
     "to_frame": "400", "output": "reactidle.bvh", "report": "reactidle.json"},
    {"a": MOCAP / "cmu/131_01.bvh", "b": MOCAP / "cmu/131_02.bvh", "output": "cmu.bvh", "report": "cmu.json",
     "no_db": "true"},
]


@needs_dask
@pytest.mark.parametrize("jobs", ["samples", "shared captures"])
def test_a_cluster_writes_the_bytes_a_local_run_writes(cluster, tmp_path, jobs):
    rows = SAMPLE_JOBS if jobs == "samples" else CAPTURE_JOBS
    if jobs == "shared captures" and not all(Path(r["a"]).exists() and Path(r["b"]).exists() for r in rows):
        pytest.skip(f"shared captures not found at {MOCAP}; set STEPCLI_MOCAP or add ../shared/mocap")
    jobs_file = write_jobs(tmp_path / "jobs.csv", rows)
    out = tmp_path / "out"  # both runs write here (the manifest's hashes cover the output paths)
    local = stepcli("batch", jobs_file, "-o", out, "-j", "2")
    assert local.returncode == (1 if jobs == "samples" else 0), local.stderr
    shutil.move(out, tmp_path / "local")
    dask = stepcli("batch", jobs_file, "-o", out, "--scheduler", cluster.address)
    assert dask.returncode == local.returncode, dask.stderr
    assert files(out) == files(tmp_path / "local")
    assert len(files(out)) == 2 * sum(1 for r in rows if "missing" not in str(r["a"])) + 1
    # The same one-line errors, and nothing on stderr but stepcli's lines.
    assert [ln for ln in dask.stderr.splitlines() if "job failed" in ln] == \
        [ln for ln in local.stderr.splitlines() if "job failed" in ln]
    assert all(ln.startswith(("stepcli: ", "batch: ")) for ln in dask.stderr.splitlines()), dask.stderr


@needs_dask
def test_a_lost_worker_and_ctrl_c_lose_no_finished_job_and_resume_finishes(cluster, tmp_path):
    pairs = [("131_01_end.bvh", "131_02_start.bvh"), ("131_02_end.bvh", "131_03_start.bvh")] * 20
    rows = [{"a": CLIPS / a, "b": CLIPS / b, "output": f"slow{i:02d}.bvh", "report": f"slow{i:02d}.json"}
            for i, (a, b) in enumerate(pairs)]
    jobs_file = write_jobs(tmp_path / "jobs.csv", rows)
    out, manifest = tmp_path / "out", tmp_path / "out" / "manifest.jsonl"
    lines = lambda: manifest.read_text().count("\n") if manifest.exists() else 0
    proc = subprocess.Popen([str(BIN / "stepcli"), "batch", str(jobs_file), "-o", str(out), "--scheduler",
                             cluster.address], stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        wait_for(lambda: lines() >= 1, "first manifest line", proc)
        os.kill(cluster.worker_pids()[0], signal.SIGKILL)  # a worker process dies; its nanny starts another
        first = lines()
        wait_for(lambda: lines() >= first + 3, "three more manifest lines", proc)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=WAIT_S)
    finally:
        if proc.poll() is None:
            with_group(proc, signal.SIGKILL)
    assert proc.returncode == 130, err.decode()
    assert err.decode().strip().splitlines()[-1] == "stepcli: interrupted"
    cluster.ready()  # a job that was running runs to its end: its files are complete, or not there
    done = statuses(manifest)
    assert 4 <= len(done) < len(rows) and set(done.values()) == {"ok"}, done
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]
    for path in out.glob("*.bvh"):
        assert io.load(path).num_frames > 0  # the reader refuses a cut-off file
    for name in done:
        assert (out / name).exists() and (out / name).with_suffix(".json").exists()
    before = {name: (out / name).stat().st_mtime_ns for name in done}

    resumed = stepcli("batch", jobs_file, "-o", out, "--scheduler", cluster.address, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert f"{len(rows) - len(done)} ok, 0 failed, {len(done)} skipped of {len(rows)} jobs" in resumed.stderr
    after = statuses(manifest)
    assert {n for n, s in after.items() if s == "skipped"} == set(done)
    assert {n for n, s in after.items() if s == "ok"} == {r["output"] for r in rows} - set(done)
    assert {name: (out / name).stat().st_mtime_ns for name in done} == before  # skipped: not written again
    reference = stepcli("batch", jobs_file, "-o", tmp_path / "local", "-j", "2")
    assert reference.returncode == 0, reference.stderr
    mine, theirs = files(out), files(tmp_path / "local")
    assert {k: v for k, v in mine.items() if k != "manifest.jsonl"} == \
        {k: v for k, v in theirs.items() if k != "manifest.jsonl"}


@needs_dask
def test_a_job_that_kills_its_worker_is_tried_twice_then_fails(cluster, tmp_path):
    cluster.ready()
    cluster.attempts.unlink(missing_ok=True)
    rows = [{"a": CLIPS / "131_01_end.bvh", "b": CLIPS / "131_02_start.bvh", "output": f"fine{i}.bvh"}
            for i in range(4)]
    rows.insert(2, {"a": CLIPS / "131_01_end.bvh", "b": CLIPS / "131_02_start.bvh", "output": "crash.bvh",
                    "report": "crash.json"})
    jobs_file = write_jobs(tmp_path / "jobs.csv", rows)
    done = stepcli("batch", jobs_file, "-o", tmp_path / "out", "--scheduler", cluster.address)
    assert done.returncode == 1, done.stderr
    failures = [ln for ln in done.stderr.splitlines() if "job failed" in ln]
    assert len(failures) == 1 and "crash.bvh" in failures[0] and "worker died" in failures[0], done.stderr
    assert cluster.attempts.read_text() == "crash.bvh\ncrash.bvh\n"  # the first try and one retry
    assert statuses(tmp_path / "out" / "manifest.jsonl") == {
        "fine0.bvh": "ok", "fine1.bvh": "ok", "crash.bvh": "failed", "fine2.bvh": "ok", "fine3.bvh": "ok"}
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "fine0.bvh", "fine1.bvh", "fine2.bvh", "fine3.bvh", "manifest.jsonl"]


@needs_dask
def test_the_environment_names_the_scheduler_and_the_option_wins(cluster, tmp_path, monkeypatch, capsys):
    from stepcli import cluster as engine

    jobs_file = write_jobs(tmp_path / "jobs.csv", SAMPLE_JOBS[:1])
    monkeypatch.setenv("STEPCLI_SCHEDULER", f"tcp://127.0.0.1:{closed_port()}")
    with monkeypatch.context() as quick:
        quick.setattr(engine, "CONNECT_TIMEOUT_S", 1.0)
        assert main(["batch", str(jobs_file), "-o", str(tmp_path / "a")]) == 1
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()
    assert main(["batch", str(jobs_file), "-o", str(tmp_path / "b"), "--scheduler", cluster.address, "-q"]) == 0
    assert (tmp_path / "b" / "cmu.bvh").exists()


def closed_port() -> int:
    """A port on 127.0.0.1 that nothing listens on (just released by this process)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@needs_dask
def test_an_unreachable_scheduler_is_one_line_exit_1_and_writes_nothing(tmp_path, monkeypatch, capsys):
    from stepcli import cluster as engine

    monkeypatch.setattr(engine, "CONNECT_TIMEOUT_S", 1.0)
    jobs_file = write_jobs(tmp_path / "jobs.csv", SAMPLE_JOBS[:1])
    address = f"tcp://127.0.0.1:{closed_port()}"
    assert main(["batch", str(jobs_file), "-o", str(tmp_path / "out"), "--scheduler", address]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"stepcli: error: {address}: cannot reach the Dask scheduler"), err
    assert not (tmp_path / "out").exists()


@needs_dask
@pytest.mark.parametrize("address", ["tcp://127.0.0.1", "nonsense::::", "udp://127.0.0.1:8786", "tcp://:8786",
                                     "tcp://127.0.0.1:99999", "inproc://x"])
def test_a_malformed_scheduler_address_is_bad_usage(tmp_path, capsys, address):
    jobs_file = write_jobs(tmp_path / "jobs.csv", SAMPLE_JOBS[:1])
    assert main(["batch", str(jobs_file), "-o", str(tmp_path / "out"), "--scheduler", address]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "expected tcp://HOST:PORT" in err[0], err
    assert not (tmp_path / "out").exists()


def test_without_the_cluster_extra_a_scheduler_is_bad_usage_naming_the_extra(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed raises ImportError
    jobs_file = write_jobs(tmp_path / "jobs.csv", SAMPLE_JOBS[:1])
    assert main(["batch", str(jobs_file), "-o", str(tmp_path / "out"), "--scheduler", "tcp://127.0.0.1:8786"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'stepcli[cluster]'" in err[0], err
    assert not (tmp_path / "out").exists()
