"""Output safety: stepcli never leaves a partial file and never writes over its inputs.

* Every file goes through temp-file-then-rename (stepcli/io/atomic.py). A
  ``stepcli transition`` or ``stepcli batch`` process killed by SIGINT or
  SIGTERM at random moments leaves only complete files (byte-identical to an
  uninterrupted run's) and no ``.tmp`` file; a signal that lands while a file
  is being written (made certain by slowing the rename) removes the
  temporary file too.
* ``-o``, ``--report``, ``--plot`` (transition), OUT (convert) and a batch
  job's output/report may not be an input file (also through a symlink or
  hard link) nor each other; the refusal is a usage error (exit 2) before any
  work, and the inputs stay byte for byte as they were.

Inputs are the shipped CMU clips in examples/clips, so nothing here skips.
``make fuzz`` sets ``STEPCLI_FUZZ_KILLS`` (default 10) random kill moments per command and signal.
"""

import hashlib
import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

import stepcli
from stepcli.cli import main

from .conftest import ROOT
from .test_output_faults import HANG_GUARD_S, signal_when

CLIPS = ROOT / "examples" / "clips"
STEPCLI = Path(sys.executable).with_name("stepcli")
KILLS = int(os.environ.get("STEPCLI_FUZZ_KILLS", "1"))  # random kill moments per command and signal
A, B = str(CLIPS / "131_01_end.bvh"), str(CLIPS / "131_02_start.bvh")
PAIRS = [("131_01_end", "131_02_start"), ("131_02_end", "131_03_start"), ("131_03_end", "131_01_start")]
needs_script = pytest.mark.skipif(not STEPCLI.exists(), reason="needs the installed stepcli script")


def digest(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def transition_argv(out: Path) -> list:
    # --no-db: a short, fixed job; a long clip (concat) so the write takes a moment.
    return ["transition", A, B, "-o", str(out / "t.bvh"), "--report", str(out / "t.json"), "--no-db",
            "--concat", "--duration", "1.0"]


def batch_jobs(folder: Path, repeat: int) -> Path:
    rows = ["a,b,output,report,no_db"] + [
        f"{CLIPS / a}.bvh,{CLIPS / b}.bvh,{a}--{b}.{i}.bvh,{a}--{b}.{i}.json,true"
        for i in range(repeat) for a, b in PAIRS]
    path = folder / "jobs.csv"
    path.write_text("\n".join(rows) + "\n")
    return path


def run_quiet(argv, **kw):
    return subprocess.run([str(STEPCLI), *argv], capture_output=True, timeout=300, **kw)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Uninterrupted runs: {file name: sha256} for the transition and the batch, and their wall times."""
    out = tmp_path_factory.mktemp("reference")
    (out / "t").mkdir()
    start = time.monotonic()
    assert run_quiet(transition_argv(out / "t")).returncode == 0
    t_seconds = time.monotonic() - start
    jobs = batch_jobs(out, repeat=4)
    start = time.monotonic()
    assert run_quiet(["batch", str(jobs), "-o", str(out / "b"), "-j", "2", "--quiet"]).returncode == 0
    b_seconds = time.monotonic() - start
    return {
        "transition": {p.name: digest(p) for p in (out / "t").iterdir()}, "transition_seconds": t_seconds,
        "batch": {p.name: digest(p) for p in (out / "b").iterdir()}, "batch_seconds": b_seconds,
        "jobs": jobs,
    }


def check_only_complete(folder: Path, expected: dict) -> int:
    """Every file in ``folder`` is one the uninterrupted run wrote, byte for byte (a batch's
    manifest: whole lines, each an ok job whose files are there); returns how many."""
    names = sorted(p.name for p in folder.iterdir()) if folder.exists() else []
    assert not [n for n in names if n.endswith(".tmp") or n.startswith(".")], names
    for name in names:
        assert name in expected, f"unexpected file {name}"
        if name == "manifest.jsonl":
            for entry in map(json.loads, (folder / name).read_text().splitlines()):
                assert entry["status"] == "ok" and all(Path(p).name in names for p in entry["outputs"]), entry
        else:
            assert digest(folder / name) == expected[name], f"{name} differs from the uninterrupted run's"
    return len(names)


# A frame of the package's own code (not the console script in bin/, nor an editable install's finder).
PACKAGE_FRAME = re.compile(r'File "' + re.escape(os.path.dirname(os.path.abspath(stepcli.__file__)) + os.sep))


def startup_interrupt(done) -> bool:
    """Whether a run ended in Python's own start-up, before ``stepcli.launch`` ran
    (nothing is written then): killed by the signal before Python handles it, or
    Python's report of a KeyboardInterrupt with no frame of the package's code, as a
    traceback or a "Fatal Python error" while ``site`` imports. From ``stepcli.launch``
    on, an interrupt is the one line and exit 130, the imports of the command line
    included (tests/test_output_faults.py)."""
    lines = done.stderr.decode().strip().splitlines()
    if done.returncode == -signal.SIGINT and not lines:
        return True
    return (bool(lines) and lines[-1] == "KeyboardInterrupt" and not PACKAGE_FRAME.search("\n".join(lines))
            and (lines[0] == "Traceback (most recent call last):" or lines[0].startswith("Fatal Python error: init")))


def test_pythons_own_start_up_is_told_from_stepcli_code():
    """What Python prints when Ctrl-C lands in its own start-up (seen in random kills: the
    flaky batch kill test of issue 21 met the "Fatal Python error" form) is not stepcli's;
    a KeyboardInterrupt out of the package's code, or an ImportError, is."""
    def run(code, err):
        return subprocess.CompletedProcess([], code, b"", err.encode())
    site = ("Fatal Python error: init_import_site: Failed to import the site module\nPython runtime state: "
            "initialized\nTraceback (most recent call last):\n  File \"<frozen site>\", line 616, in <module>\n"
            "  File \"/venv/lib/python3.11/site-packages/__editable___stepcli_0_1_0_finder.py\", line 7\n"
            "KeyboardInterrupt\n")
    streams = "Fatal Python error: init_sys_streams: can't initialize sys standard streams\nKeyboardInterrupt\n"
    ours = f"Traceback (most recent call last):\n  File \"{Path(stepcli.__file__).parent / 'cli.py'}\", " \
           "line 5, in main\nKeyboardInterrupt\n"
    numpy = "Traceback (most recent call last):\nImportError: numpy._core.multiarray failed to import\n"
    assert startup_interrupt(run(1, site)) and startup_interrupt(run(1, streams))
    assert startup_interrupt(run(-signal.SIGINT, ""))
    assert not startup_interrupt(run(1, ours)) and not startup_interrupt(run(1, numpy))


def check_exit(done, how, counts) -> None:
    """A killed run ends finished (0), interrupted (130, one line) or, killed during
    Python's own start-up, by Python's default handling; never an internal error."""
    err = done.stderr.decode()
    if done.returncode == 0:
        counts["finished"] += 1
    elif done.returncode == 130 and err.strip().splitlines()[-1:] == ["stepcli: interrupted"]:
        assert "internal error" not in err and "Traceback" not in err, err
        counts["interrupted"] += 1
    elif how == signal.SIGINT and startup_interrupt(done) or how == signal.SIGTERM and done.returncode == -how:
        counts["killed while starting"] += 1
    else:
        raise AssertionError(f"exit {done.returncode}: {err}")


def interrupt(argv, seconds: float, how: int) -> subprocess.CompletedProcess:
    """Start stepcli, send signal ``how`` after ``seconds``, wait for it to end."""
    proc = subprocess.Popen([str(STEPCLI), *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    time.sleep(seconds)
    if proc.poll() is None:
        if how == signal.SIGINT:
            os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C in a terminal: the whole group
        else:
            proc.send_signal(signal.SIGTERM)  # as kill(1) or a make job being stopped
    out, err = proc.communicate(timeout=120)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


SIGNALS = [pytest.param(signal.SIGINT, id="SIGINT"), pytest.param(signal.SIGTERM, id="SIGTERM")]


def kill_at_random(tmp_path, name, argv_for, seconds, expected, how):
    """Run ``argv_for(out)`` KILLS times, each sent ``how`` at a random moment within
    1.1 x its usual ``seconds``: each run must end cleanly and leave only complete
    files byte-identical to ``expected`` (all of them when it finished)."""
    rng = random.Random(f"{name}-{how}")
    counts = Counter()
    for k in range(KILLS):
        out = tmp_path / f"run{k}"
        out.mkdir()
        done = interrupt(argv_for(out), rng.uniform(0.0, 1.1 * seconds), how)
        check_exit(done, how, counts)
        written = check_only_complete(out, expected)
        counts["files kept"] += written
        if done.returncode == 0:
            assert written == len(expected)
    print(f"\n{name} {how.name}: {dict(counts)}")


@needs_script
@pytest.mark.parametrize("how", SIGNALS)
def test_transition_killed_at_random_moments_leaves_only_complete_files(tmp_path, reference, how):
    kill_at_random(tmp_path, "transition", transition_argv, reference["transition_seconds"],
                   reference["transition"], how)


@needs_script
@pytest.mark.parametrize("how", SIGNALS)
def test_batch_killed_at_random_moments_leaves_only_complete_files(tmp_path, reference, how):
    kill_at_random(tmp_path, "batch",
                   lambda out: ["batch", str(reference["jobs"]), "-o", str(out), "-j", "2", "--quiet"],
                   reference["batch_seconds"], reference["batch"], how)


# A stepcli that, once it has written its first temporary file (the clip's), tells the test
# and waits 3 s: the signal surely lands while a temporary file exists and nothing is renamed.
SLOW_WRITE = """
import os, sys, time
from stepcli.io import atomic
real, marker = atomic.Transaction.write_bytes, sys.argv.pop(1)
def slow(self, path, data):
    real(self, path, data)
    if not os.path.exists(marker):
        open(marker, "w").close()
        time.sleep(3)
atomic.Transaction.write_bytes = slow
from stepcli.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("how", SIGNALS)
def test_signal_while_a_file_is_being_written_removes_the_temporary_file(tmp_path, how):
    out, marker = tmp_path / "out", tmp_path / "written"
    out.mkdir()

    def ready():  # the clip's temporary file written, nothing renamed
        return marker.exists() and [p.name.endswith(".tmp") for p in out.iterdir()] == [True]
    code, err = signal_when([sys.executable, "-c", SLOW_WRITE, str(marker), *transition_argv(out)], ready, how,
                            group=how == signal.SIGINT)
    assert code == 130, err
    assert err.strip().splitlines()[-1] == "stepcli: interrupted"
    assert list(out.iterdir()) == []



# A stepcli whose signals are probed all through its run: a thread sends SIGUSR1 again as soon as the
# last one was handled; the handler, like SIGINT's and SIGTERM's, is Python's, so it runs only between
# two steps of Python code, and the CPU seconds from a sending to its handling are a stretch no signal
# could interrupt. The longest is written down at the end.
SIGNAL_PROBE = """
import os, signal, sys, threading, time
from stepcli.cli import main
report, sent, longest = sys.argv.pop(1), [], [0.0]
def handled(signum, frame):
    if sent:
        longest[0] = max(longest[0], time.process_time() - sent.pop())
def probe():
    while True:
        if not sent:
            sent.append(time.process_time())
            os.kill(os.getpid(), signal.SIGUSR1)
        time.sleep(0.005)
signal.signal(signal.SIGUSR1, handled)
threading.Thread(target=probe, daemon=True).start()
code = main(sys.argv[1:])
with open(report, "w") as f:
    f.write(repr(longest[0]))
sys.exit(code)
"""


def test_signals_are_handled_promptly_all_through_a_long_transition(tmp_path):
    """Issue 22: at 1 kHz over 12 s (inside the limits) the COM plan was a dense least squares that ran
    for minutes in one numpy call, and SIGTERM waited about 90 s for it. All through a 10,001-frame
    transition (1 kHz, 10 s; reading, planning, solving, the report and writing), no stretch a signal
    waits for is now longer than 2 s of CPU time (CPU, not wall time, so a busy machine does not change
    it; the dense solve was one of 200 s)."""
    from stepcli import io
    from stepcli.convert import resample

    clips = []
    for name in ("cmu_131_01_start", "cmu_131_01_end"):
        path = tmp_path / f"{name}_1khz.bvh"
        io.save(resample(io.load(ROOT / "sample_bvh" / f"{name}.bvh"), 1000.0), path)
        clips.append(str(path))
    longest = tmp_path / "longest"
    done = subprocess.run([sys.executable, "-c", SIGNAL_PROBE, str(longest), "transition", *clips, "--duration",
                           "10", "-o", str(tmp_path / "t.bvh"), "--report", str(tmp_path / "t.json"), "--quiet"],
                          capture_output=True, timeout=HANG_GUARD_S)
    assert done.returncode == 0, done.stderr.decode()
    assert json.loads((tmp_path / "t.json").read_text())["chosen"]["frames"]["count"] == 10_001
    assert float(longest.read_text()) < 2.0, "CPU seconds a signal waited"

# ---------------------------------------------------------------- never over an input

@pytest.fixture
def inputs(tmp_path):
    """Copies of two clips in a temp folder, a symlink and a hard link to A; returns (folder, digests)."""
    for name, source in (("a.bvh", A), ("b.bvh", B)):
        (tmp_path / name).write_bytes(Path(source).read_bytes())
    (tmp_path / "link.bvh").symlink_to(tmp_path / "a.bvh")
    os.link(tmp_path / "b.bvh", tmp_path / "hard.bvh")
    (tmp_path / "map.json").write_text("{}")
    return tmp_path, {n: digest(tmp_path / n) for n in ("a.bvh", "b.bvh", "map.json")}


def _refused(capsys, argv, words):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("stepcli: error: ") and words in err, err


TRANSITION_OVERWRITES = [
    (["-o", "a.bvh"], "-o a.bvh would overwrite the input"),
    (["-o", "b.bvh"], "-o b.bvh would overwrite the input"),
    (["-o", "link.bvh"], "would overwrite the input"),
    (["-o", "hard.bvh"], "would overwrite the input"),
    (["-o", "out.bvh", "--report", "b.bvh"], "--report b.bvh would overwrite the input"),
    (["-o", "out.bvh", "--report", "a.bvh"], "--report a.bvh would overwrite the input"),
    (["-o", "out.bvh", "--report", "out.bvh"], "--report out.bvh is the file -o out.bvh writes too"),
    (["-o", "out.bvh", "--plot", "a.bvh"], "--plot a.bvh would overwrite the input"),
    (["-o", "out.bvh", "--plot", "out.bvh"], "is the file -o out.bvh writes too"),
    (["-o", "out.bvh", "--report", "r.json", "--plot", "r.json"], "is the file --report r.json writes too"),
    (["-o", "map.json", "--joint-map", "map.json"], "-o map.json would overwrite the input"),
]


@pytest.mark.parametrize("extra,words", TRANSITION_OVERWRITES, ids=[" ".join(c[0]) for c in TRANSITION_OVERWRITES])
def test_transition_refuses_to_write_over_an_input(inputs, capsys, monkeypatch, extra, words):
    folder, before = inputs
    monkeypatch.chdir(folder)
    _refused(capsys, ["transition", "a.bvh", "b.bvh", "--no-db", *extra], words)
    assert {n: digest(folder / n) for n in before} == before
    assert not (folder / "out.bvh").exists() and not (folder / "r.json").exists()


@pytest.mark.parametrize("dst", ["a.bvh", "./a.bvh", "link.bvh"])
def test_convert_refuses_to_write_over_its_input(inputs, capsys, monkeypatch, dst):
    folder, before = inputs
    monkeypatch.chdir(folder)
    _refused(capsys, ["convert", "a.bvh", dst, "--frames", "0:3"], f"OUT {dst} would overwrite the input a.bvh")
    assert {n: digest(folder / n) for n in before} == before
    assert (folder / "link.bvh").is_symlink()


@pytest.mark.parametrize("output,report", [("a.bvh", None), ("x.bvh", "b.bvh"), ("link.bvh", None),
                                           ("hard.bvh", None), ("x.bvh", "x.bvh")])
def test_batch_refuses_jobs_writing_over_an_input(inputs, capsys, output, report):
    folder, before = inputs
    row = {"a": "a.bvh", "b": "b.bvh", "output": output, "no_db": "true", **({"report": report} if report else {})}
    jobs = folder / "jobs.csv"
    jobs.write_text(",".join(row) + "\n" + ",".join(row.values()) + "\n")
    assert main(["batch", str(jobs), "-o", str(folder), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("stepcli: error: "), err
    assert {n: digest(folder / n) for n in before} == before
    assert not (folder / "x.bvh").exists()


def test_batch_refuses_a_job_writing_over_the_jobs_file(tmp_path, capsys):
    jobs = tmp_path / "jobs.json"
    text = json.dumps([{"a": A, "b": B, "output": "x.bvh", "report": "jobs.json", "no_db": True}])
    jobs.write_text(text)
    assert main(["batch", str(jobs), "-o", str(tmp_path), "--quiet"]) == 2
    assert "would overwrite" in capsys.readouterr().err
    assert jobs.read_text() == text
    assert not (tmp_path / "x.bvh").exists()
