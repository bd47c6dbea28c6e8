"""stepcli batch --scheduler: jobs on a real Dask cluster, a scheduler and two workers started here.

The cluster (tools/dask_cluster.py) listens on 127.0.0.1 only (its dashboards
too), on ports it picks itself; its scheduler retries a job whose worker dies
once and counts only the jobs a worker is running when it dies, as
docs/pipelines.md advises. Outputs must be byte-identical to a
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
import threading
from pathlib import Path

import pytest

from stepcli import io
from stepcli.cli import main

from tools import dask_cluster

from .conftest import MOCAP, ROOT, SAMPLES, timeless
from .test_determinism import write_jobs
from .test_output_faults import wait_for

HAVE_DASK = importlib.util.find_spec("distributed") is not None
NO_DASK = "the cluster extra is not installed (make cluster, or pip install 'stepcli[cluster]')"
needs_dask = pytest.mark.skipif(not HAVE_DASK, reason=NO_DASK)
BIN = Path(sys.executable).parent
CLIPS = ROOT / "examples" / "clips"
WAIT_S = dask_cluster.WAIT_S  # a hang guard only: nothing is asserted about time
PRELOAD = Path(__file__).with_name("cluster_preload.py")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    if not HAVE_DASK:
        pytest.skip(NO_DASK)
    if not dask_cluster.DASK.exists():
        pytest.skip(f"no dask command beside {sys.executable}")
    folder = tmp_path_factory.mktemp("cluster")
    attempts = folder / "attempts.txt"
    with dask_cluster.LoopbackCluster(folder, workers=2, preload=PRELOAD,
                                      env={"STEPCLI_TEST_ATTEMPTS": str(attempts)}) as running:
        running.attempts = attempts
        yield running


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
def test_relative_paths_are_recorded_as_a_local_run_records_them(cluster, tmp_path):
    """Issue 21: a report written through --scheduler recorded its clips as ABSOLUTE/jobs/../clip.bvh;
    it records them as the local engine does (normalised, relative to where the batch was started)."""
    (tmp_path / "clips").mkdir()
    (tmp_path / "jobs").mkdir()
    for name in ("131_01_end.bvh", "131_02_start.bvh"):
        shutil.copy(CLIPS / name, tmp_path / "clips" / name)
    write_jobs(tmp_path / "jobs" / "jobs.csv", [
        {"a": "../clips/131_01_end.bvh", "b": "../clips/131_02_start.bvh", "output": "t.bvh", "report": "t.json",
         "no_db": "true"}])
    local = stepcli("batch", "jobs/jobs.csv", "-o", "local", "-j", "1", cwd=tmp_path)
    dask = stepcli("batch", "jobs/jobs.csv", "-o", "dask", "--scheduler", cluster.address, cwd=tmp_path)
    assert local.returncode == dask.returncode == 0, (local.stderr, dask.stderr)
    recorded = [json.loads((tmp_path / run / "t.json").read_text())["inputs"] for run in ("local", "dask")]
    assert recorded[0] == recorded[1]
    assert (recorded[0]["a"], recorded[0]["b"]) == ("clips/131_01_end.bvh", "clips/131_02_start.bvh")
    manifests = [json.loads((tmp_path / run / "manifest.jsonl").read_text())["inputs"] for run in ("local", "dask")]
    assert manifests[0] == manifests[1]
    assert (tmp_path / "dask" / "t.bvh").read_bytes() == (tmp_path / "local" / "t.bvh").read_bytes()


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
            dask_cluster.signal_group(proc, signal.SIGKILL)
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
def test_a_lost_scheduler_is_one_line_and_exit_1_and_a_local_resume_finishes(tmp_path):
    rows = [{"a": CLIPS / "131_01_end.bvh", "b": CLIPS / "131_02_start.bvh", "output": f"slow{i:02d}.bvh"}
            for i in range(30)]
    jobs_file = write_jobs(tmp_path / "jobs.csv", rows)
    out, manifest = tmp_path / "out", tmp_path / "out" / "manifest.jsonl"
    (tmp_path / "cluster").mkdir()
    with dask_cluster.LoopbackCluster(tmp_path / "cluster", workers=1, preload=PRELOAD) as own:
        proc = subprocess.Popen([str(BIN / "stepcli"), "batch", str(jobs_file), "-o", str(out), "--scheduler",
                                 own.address], stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
        try:
            wait_for(lambda: manifest.exists() and manifest.read_text().count("\n") >= 2, "two manifest lines", proc)
            dask_cluster.signal_group(own.processes[0], signal.SIGKILL)  # the scheduler
            _, err = proc.communicate(timeout=WAIT_S)
        finally:
            if proc.poll() is None:
                dask_cluster.signal_group(proc, signal.SIGKILL)
    lines = err.decode().strip().splitlines()
    assert proc.returncode == 1 and len(lines) == 1 and "lost the Dask scheduler" in lines[0], lines
    done = statuses(manifest)
    assert 2 <= len(done) < len(rows) and set(done.values()) == {"ok"}, done
    resumed = stepcli("batch", jobs_file, "-o", out, "--resume", "-j", "2")  # the same hashes, locally
    assert resumed.returncode == 0, resumed.stderr
    assert {n for n, s in statuses(manifest).items() if s == "skipped"} == set(done)
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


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
def test_a_scheduler_without_workers_is_one_line_exit_1_and_writes_nothing(tmp_path, monkeypatch, capsys):
    from stepcli import cluster as engine

    monkeypatch.setattr(engine, "CONNECT_TIMEOUT_S", 1.0)
    jobs_file = write_jobs(tmp_path / "jobs.csv", SAMPLE_JOBS[:1])
    (tmp_path / "cluster").mkdir()
    with dask_cluster.LoopbackCluster(tmp_path / "cluster", workers=0) as empty:
        assert main(["batch", str(jobs_file), "-o", str(tmp_path / "out"), "--scheduler", empty.address]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the Dask scheduler has no workers" in err[0], err
    assert not (tmp_path / "out").exists()


class _Listener:
    """A server on 127.0.0.1 that is no Dask scheduler, in a thread: ``silent`` takes connections and never
    answers, ``http`` is an HTTP server, ``garbage`` sends bytes that are not Dask's protocol."""

    def __init__(self, kind: str):
        self.kind, self.server, self.open = kind, socket.create_server(("127.0.0.1", 0)), []
        self.port = self.server.getsockname()[1]
        threading.Thread(target=self.serve, daemon=True).start()

    def serve(self):
        while True:
            try:
                conn, _ = self.server.accept()
            except OSError:
                return
            self.open.append(conn)
            try:
                if self.kind == "garbage":
                    conn.sendall(b"\xff" * 64 + b"HELLO\r\n" * 8)
                elif self.kind == "http":
                    conn.settimeout(5.0)
                    if b"\r\n\r\n" in conn.recv(65536):
                        conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
            except OSError:
                pass

    def close(self):
        for conn in [self.server, *self.open]:
            conn.close()


# The command line with a 1 s connection bound (10 s as shipped), so the tests are quick.
QUICK_CONNECT = """
import sys
from stepcli import cluster
cluster.CONNECT_TIMEOUT_S = 1.0
from stepcli.cli import main
sys.exit(main(sys.argv[1:]))
"""


@needs_dask
@pytest.mark.parametrize("kind, scheme, expected", [
    ("silent", "tcp", "not a Dask scheduler: it takes connections but gave no Dask answer within 1 s"),
    ("http", "tcp", "not a Dask scheduler"),
    ("garbage", "tcp", "not a Dask scheduler: its answer is not Dask's protocol"),
    ("garbage", "tls", "cannot connect: TLS expects"),
])
def test_an_address_that_is_no_dask_scheduler_is_one_line_and_exit_1(tmp_path, kind, scheme, expected):
    """Issue 22: an HTTP server or a silent listener hung `batch --scheduler` for more than 240 s; a server
    sending other bytes gave `internal error: ValueError` and a Client.__del__ traceback, tls:// a
    traceback. Now one line, exit 1, within the connection bound, nothing written."""
    jobs_file = write_jobs(tmp_path / "jobs.csv", SAMPLE_JOBS[:1])
    server = _Listener(kind)
    try:
        done = subprocess.run([sys.executable, "-c", QUICK_CONNECT, "batch", str(jobs_file), "-o",
                               str(tmp_path / "out"), "--scheduler", f"{scheme}://127.0.0.1:{server.port}"],
                              capture_output=True, text=True, timeout=120)
    finally:
        server.close()
    err = done.stderr.strip().splitlines()
    assert done.returncode == 1 and len(err) == 1, done.stderr
    assert err[0].startswith(f"stepcli: error: {scheme}://127.0.0.1:{server.port}: {expected}"), err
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


def test_local_processes_and_a_scheduler_are_not_asked_for_together(tmp_path, capsys):
    jobs_file = write_jobs(tmp_path / "jobs.csv", SAMPLE_JOBS[:1])
    assert main(["batch", str(jobs_file), "-o", str(tmp_path / "out"), "-j", "2", "--scheduler", "tcp://h:1"]) == 2
    assert "-j is the number of local processes" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@needs_dask
def test_the_dask_settings_the_docs_quote_are_dasks_and_the_tests():
    import dask.config
    import distributed  # noqa: F401 -- adds its defaults to dask's

    scheduler = dask.config.merge(*dask.config.defaults)["distributed"]["scheduler"]
    text = " ".join((ROOT / "docs" / "pipelines.md").read_text(encoding="utf-8").split())
    assert f"Dask's default `allowed-failures` is {scheduler['allowed-failures']}" in text
    assert f"(`worker-saturation` {scheduler['worker-saturation']:g} queues one more per thread)" in text
    for name in ("ALLOWED_FAILURES", "WORKER_SATURATION"):  # the advised settings, as the test cluster runs
        variable = f"DASK_DISTRIBUTED__SCHEDULER__{name}"
        assert f"{variable}={dask_cluster.SETTINGS[variable]}" in text
