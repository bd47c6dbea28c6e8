"""Faults while writing, and bounds on work (issue 15).

* A command's outputs (clip, report, plot) appear together or not at all:
  every output folder is checked before any work, every file is written to
  a temporary file first and all are renamed only once all are written, so
  a missing or read-only folder, a full disk, a plot that cannot be drawn or
  a SIGTERM leaves nothing (or, after the renames, everything).
* ``-o -``: a short write to standard output is an error (exit 1); a closed
  pipe ends the run quietly with a non-zero exit.
* New files get the umask's mode; a replaced file keeps its own.
* The BVH writer's indentation stops at a depth, so output grows linearly.
* FBX the writer cannot make readable is refused on writing.
* ``--plot`` draws multi-step (``steps``) reports.
* Steps planned, frames synthesised and durations are bounded up front.
* Orphaned batch workers stop when their parent dies; Ctrl-C while workers
  start, or a signal after a command has finished, gives no traceback.

Process tests wait on files and process states, never on time; their
timeouts only stop a hung test.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from stepcli import api, io, plot, report
from stepcli.body.motion import Motion
from stepcli.step import plan, sequence
from stepcli.cli import main
from stepcli.errors import StepcliError
from stepcli.io import bvh, fbx

from .conftest import ROOT
from .test_input_limits import bounded_memory, chain_bvh, one_error_line

CLIPS = ROOT / "examples" / "clips"
A, B = str(CLIPS / "131_01_end.bvh"), str(CLIPS / "131_02_start.bvh")
STEPCLI = Path(sys.executable).with_name("stepcli")
HANG_GUARD_S = 300  # only stops a hung test; nothing is asserted about time
needs_script = pytest.mark.skipif(not STEPCLI.exists(), reason="needs the installed stepcli script")
needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")


def transition(out: Path, *extra) -> list:
    return ["transition", A, B, "--no-db", "-o", str(out / "t.bvh"), "--report", str(out / "t.json"), *extra]


def steps(out: Path, *extra) -> list:
    return ["steps", A, "--footprints", "L:0,0", "-o", str(out / "s.bvh"), "--report", str(out / "s.json"), *extra]


def on_a_full_disk(monkeypatch, prefix: str):
    """Make writing the temporary file of the output whose name starts with ``prefix``
    fail with ENOSPC (its descriptor is /dev/full); returns the /dev/full descriptor to close."""
    real_open = os.open
    full = real_open("/dev/full", os.O_WRONLY)

    def open_on_a_full_disk(path, flags, mode=0o777, *args, **kwargs):
        fd = real_open(path, flags, mode, *args, **kwargs)
        if os.path.basename(os.fspath(path)).startswith(prefix):
            os.dup2(full, fd)
        return fd
    monkeypatch.setattr(os, "open", open_on_a_full_disk)
    return full


def files(folder: Path) -> list:
    return sorted(p.name for p in folder.iterdir()) if folder.exists() else []


def wait_for(condition, what: str, proc=None):
    """Poll ``condition()`` until true; fail if ``proc`` ended first or the hang guard passed."""
    deadline = time.monotonic() + HANG_GUARD_S
    while not condition():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the process ended before {what}: {proc.stderr.read().decode()}")
        assert time.monotonic() < deadline, f"hung: no {what} after {HANG_GUARD_S} s"
        time.sleep(0.02)


def signal_when(argv, ready, how, group=False) -> tuple:
    """Run ``argv``, send ``how`` once ``ready()`` (files the process writes exist)
    to it or, with ``group``, to its process group as Ctrl-C does; wait for the
    end. (exit code, stderr text)."""
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        wait_for(ready, "the moment to signal", proc)
        os.killpg(proc.pid, how) if group else proc.send_signal(how)
        _, err = proc.communicate(timeout=HANG_GUARD_S)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    return proc.returncode, err.decode()


# ---------------------------------------------------------------- defect 3: indentation

def test_bvh_output_grows_linearly_with_hierarchy_depth_and_round_trips():
    shallow = bvh.parse(chain_bvh(depth=50))
    deep = bvh.parse(chain_bvh(depth=5000))
    per_joint = lambda m: len(bvh.format_bvh(m)) / m.skeleton.num_joints
    assert per_joint(deep) < 1.5 * per_joint(shallow), per_joint(deep)
    again = bvh.parse(bvh.format_bvh(deep))
    assert again.skeleton.names == deep.skeleton.names
    assert np.array_equal(again.skeleton.parents, deep.skeleton.parents)
    assert bvh.format_bvh(again) == bvh.format_bvh(deep)


def test_bvh_names_that_would_not_read_back_are_refused_on_writing(tmp_path):
    motion = bvh.parse(chain_bvh(depth=2))
    for name in ("two\nlines", " padded", ""):
        sk = motion.skeleton
        bad = Motion(type(sk)(names=(name, sk.names[1]), parents=sk.parents, offsets=sk.offsets,
                              channels=sk.channels, end_sites=sk.end_sites), motion.rotations, motion.translations,
                     motion.frame_time)
        with pytest.raises(StepcliError, match="would not read back"):
            bvh.write(bad, tmp_path / "x.bvh")
    assert files(tmp_path) == []


# ---------------------------------------------------------------- defect 5: all outputs together

@pytest.mark.parametrize("extra", [["--report", "nodir/r.json"], ["--plot", "nodir/p.png"],
                                   ["--plot", "/proc/self/p.png"]], ids=["report", "plot", "plot unwritable"])
def test_an_output_into_a_missing_or_unwritable_folder_writes_nothing(tmp_path, capsys, monkeypatch, extra):
    monkeypatch.chdir(tmp_path)
    line = one_error_line(capsys, ["transition", A, B, "--no-db", "-o", "o.bvh", *extra], 1)
    assert extra[1] in line and "cannot write" in line
    assert files(tmp_path) == []


def test_output_folders_are_checked_before_any_work(tmp_path, capsys):
    # A cannot be read either: the folder is refused first, before A is read.
    broken = tmp_path / "broken.bvh"
    broken.write_text("not a clip\n")
    line = one_error_line(capsys, ["transition", str(broken), B, "-o", str(tmp_path / "o.bvh"),
                                   "--report", str(tmp_path / "nodir" / "r.json")], 1)
    assert "nodir" in line and "HIERARCHY" not in line


def test_a_plot_that_cannot_be_drawn_leaves_no_clip_and_no_report(tmp_path, capsys, monkeypatch):
    def broken(rep):
        raise StepcliError("the plot cannot be drawn")
    monkeypatch.setattr(plot, "png_bytes", broken)
    one_error_line(capsys, transition(tmp_path, "--plot", str(tmp_path / "p.png")), 1)
    assert files(tmp_path) == []


def test_a_full_disk_on_the_report_leaves_no_clip(tmp_path, capsys, monkeypatch):
    """The report's temporary file is put on /dev/full, so writing it fails with ENOSPC."""
    full = on_a_full_disk(monkeypatch, ".t.json.")
    try:
        line = one_error_line(capsys, transition(tmp_path), 1)
    finally:
        os.close(full)
    assert "t.json" in line and "No space left" in line
    assert files(tmp_path) == []


@pytest.mark.parametrize("command", [transition, steps], ids=["transition", "steps"])
def test_clip_report_plot_and_page_are_written_together(tmp_path, capsys, command):
    pytest.importorskip("matplotlib")
    argv = command(tmp_path, "--plot", str(tmp_path / "p.png"), "--view", str(tmp_path / "v.html"))
    assert main(argv) == 0, capsys.readouterr().err
    name = "t" if command is transition else "s"
    assert files(tmp_path) == sorted([f"{name}.bvh", f"{name}.json", "p.png", "v.html"])


@pytest.mark.parametrize("command", [transition, steps], ids=["transition", "steps"])
def test_a_plot_that_cannot_be_drawn_leaves_no_clip_report_or_page(tmp_path, capsys, monkeypatch, command):
    pytest.importorskip("matplotlib")
    def broken(rep):
        raise StepcliError("the plot cannot be drawn")
    monkeypatch.setattr(plot, "png_bytes", broken)
    one_error_line(capsys, command(tmp_path, "--plot", str(tmp_path / "p.png"), "--view", str(tmp_path / "v.html")), 1)
    assert files(tmp_path) == []


@pytest.mark.parametrize("command", [transition, steps], ids=["transition", "steps"])
def test_a_full_disk_on_the_viewer_page_leaves_no_clip_or_report(tmp_path, capsys, monkeypatch, command):
    full = on_a_full_disk(monkeypatch, ".v.html.")
    try:
        line = one_error_line(capsys, command(tmp_path, "--view", str(tmp_path / "v.html")), 1)
    finally:
        os.close(full)
    assert "v.html" in line and "No space left" in line
    assert files(tmp_path) == []


def test_db_stats_figures_are_written_together(tmp_path, capsys, monkeypatch):
    pytest.importorskip("matplotlib")
    full = on_a_full_disk(monkeypatch, ".com.png.")
    try:
        line = one_error_line(capsys, ["db", "stats", "--foot-plot", str(tmp_path / "foot.png"),
                                       "--com-plot", str(tmp_path / "com.png")], 1)
    finally:
        os.close(full)
    assert "com.png" in line and "No space left" in line
    assert files(tmp_path) == []  # not the foot figure alone


def test_an_output_with_a_name_near_the_length_limit_is_written(tmp_path, capsys):
    # 250 bytes is a valid name; its temporary file's name must still fit in 255.
    name = "n" * 246 + ".bvh"
    assert main(["transition", A, B, "--no-db", "-o", str(tmp_path / name)]) == 0, capsys.readouterr().err
    assert files(tmp_path) == [name]


# The first os.replace (the clip's) signals the test, then sleeps: a SIGTERM lands right after
# the clip is in place. Outputs must then be all there or none, never the clip alone.
AFTER_FIRST_RENAME = """
import os, sys, time
real, marker = os.replace, sys.argv.pop(1)
def replace(src, dst):
    real(src, dst)
    if not os.path.exists(marker):
        open(marker, "w").close()
        time.sleep(3)
os.replace = replace
from stepcli.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_right_after_the_clip_is_renamed_leaves_all_outputs_or_none(tmp_path, how):
    out, marker = tmp_path / "out", tmp_path / "renamed"
    out.mkdir()
    code, err = signal_when([sys.executable, "-c", AFTER_FIRST_RENAME, str(marker), *transition(out)],
                            marker.exists, how, group=how == signal.SIGINT)
    assert code == 130, err
    assert files(out) in ([], ["t.bvh", "t.json"]), files(out)
    if files(out):
        assert report.read(out / "t.json")["tool"] == "stepcli" and bvh.read(out / "t.bvh").num_frames > 0


@needs_script
def test_convert_refuses_a_missing_output_folder_before_reading(tmp_path, capsys):
    broken = tmp_path / "broken.bvh"
    broken.write_text("not a clip\n")
    line = one_error_line(capsys, ["convert", str(broken), str(tmp_path / "no" / "o.bvh")], 1)
    assert "does not exist" in line and "HIERARCHY" not in line


# ---------------------------------------------------------------- defect 6: -o - short writes, closed pipes

@needs_script
def test_stdout_on_a_full_device_is_an_error(tmp_path):
    with open("/dev/full", "wb") as full:
        done = subprocess.run([str(STEPCLI), "transition", A, B, "--no-db", "-o", "-", "--report",
                               str(tmp_path / "r.json")], stdout=full, stderr=subprocess.PIPE, text=True,
                              timeout=HANG_GUARD_S)
    assert done.returncode == 1, done.stderr
    assert done.stderr.count("\n") == 1 and "standard output: cannot write: No space left" in done.stderr
    assert files(tmp_path) == []  # the report is not kept without its clip


@needs_script
@pytest.mark.parametrize("argv", [["inspect", A], ["inspect", A, "--json"], ["diff", A, A, "--json"]],
                         ids=["inspect", "inspect --json", "diff --json"])
def test_any_command_writing_to_a_full_device_gives_one_line(argv):
    with open("/dev/full", "wb") as full:
        done = subprocess.run([str(STEPCLI), *argv], stdout=full, stderr=subprocess.PIPE, text=True,
                              timeout=HANG_GUARD_S)
    assert done.returncode == 1, done.stderr
    assert done.stderr.count("\n") == 1 and "No space left" in done.stderr, done.stderr
    assert "internal error" not in done.stderr


@needs_script
def test_a_closed_pipe_ends_quietly_with_a_non_zero_exit(tmp_path):
    # --concat: about 180 KB, more than a pipe holds, so the writer is still writing when the reader goes.
    proc = subprocess.Popen([str(STEPCLI), "transition", A, B, "--no-db", "--concat", "-o", "-",
                             "--report", str(tmp_path / "r.json")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert len(proc.stdout.read(10)) == 10
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait(timeout=HANG_GUARD_S)
    assert proc.returncode != 0
    assert err == "", err
    assert files(tmp_path) == []


# ---------------------------------------------------------------- defect 7: --plot of multi-step reports

def ahead_of_a(legs: float) -> tuple:
    """(A's stance feet, the floor vector ``legs`` leg lengths ahead of A's facing at its last frame)."""
    a = io.load(A)
    body = api.body_of(a)
    feet, facing = sequence.stance_at(a, body, None)
    return feet, plan.rotate(np.array([1.0, 0.0]), facing) * legs * body.leg_length


def test_plot_draws_a_steps_report(tmp_path, capsys):
    rep_path, png = tmp_path / "s.json", tmp_path / "s.png"
    feet, ahead = ahead_of_a(0.4)
    prints = [("L", feet["left"] + ahead), ("R", feet["right"] + 2 * ahead), ("L", feet["left"] + 3 * ahead)]
    text = ";".join(f"{side}:{x},{z}" for side, (x, z) in prints)
    assert main(["steps", A, "--footprints", text, "-o", str(tmp_path / "s.bvh"),
                 "--report", str(rep_path)]) == 0, capsys.readouterr().err
    rep = report.read(rep_path)
    assert rep["kind"] == "steps"
    assert main(["plot", str(rep_path), "-o", str(png)]) == 0, capsys.readouterr().err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    top, foot_speed, com_speed = plot.figure(rep).axes[:3]
    total = rep["chosen"]["duration"]
    for ax in (foot_speed, com_speed):  # the speeds run over the whole sequence
        assert max(line.get_xdata()[-1] for line in ax.get_lines() if len(line.get_xdata()) > 2) >= 0.999 * total
    # Every step's stepping foot is drawn, desired and achieved, under one legend entry.
    foot_lines = [line for line in top.get_lines() if line.get_color() == plot.FOOT_COLOUR]
    assert len(foot_lines) == 2 * len(prints)
    assert [line.get_label() for line in foot_lines].count("stepping foot achieved") == 1


def test_transition_plot_of_a_target_beyond_one_step(tmp_path, capsys):
    png = tmp_path / "far.png"
    feet, ahead = ahead_of_a(3.0)
    x, z = feet["left"] + ahead
    assert main(["transition", A, B, "--no-db", f"--foot={x},{z}", "-o", str(tmp_path / "far.bvh"),
                 "--report", str(tmp_path / "far.json"), "--plot", str(png)]) == 0, capsys.readouterr().err
    assert report.read(tmp_path / "far.json")["kind"] == "steps"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------- defect 8: bounds on work

BOUNDS = [
    (["transition", A, B, "--no-db", "--max-steps", "1000000000", "--foot=1e5,0", "-o", "{out}"],
     "STEPCLI_MAX_STEPS"),
    (["transition", A, B, "--no-db", "--duration", "1e6", "-o", "{out}"], "STEPCLI_MAX_DURATION_S"),
    (["transition", A, B, "--no-db", "--foot=1e9,0", "-o", "{out}"], "1e+06 m"),
    (["transition", A, B, "--no-db", "--step=1e9,0", "--stepping-foot", "left", "-o", "{out}"], "1e+06 m"),
    (["steps", A, "--footprints", ";".join(["L:0,0", "R:0,0"] * 60), "-o", "{out}"], "STEPCLI_MAX_STEPS"),
    (["steps", A, "--footprints", "L:8,10", "--durations", "1e6", "-o", "{out}"], "STEPCLI_MAX_DURATION_S"),
]


@needs_script
@pytest.mark.parametrize("argv,words", BOUNDS, ids=["--max-steps 1e9", "--duration 1e6", "--foot 1e9,0",
                                                    "--step 1e9,0", "120 footprints", "steps --durations 1e6"])
def test_work_beyond_the_bounds_is_refused_up_front(tmp_path, argv, words):
    # In a process with bounded memory: before the bounds these ran for minutes or took gigabytes.
    out = tmp_path / "o.bvh"
    done = subprocess.run([str(STEPCLI), *[a.format(out=out) for a in argv]], capture_output=True, text=True,
                          timeout=HANG_GUARD_S, preexec_fn=bounded_memory)
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and words in done.stderr, done.stderr
    assert not out.exists()


def test_work_bounds_can_be_raised(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("STEPCLI_MAX_DURATION_S", "0.5")
    line = one_error_line(capsys, ["transition", A, B, "--no-db", "--duration", "0.6", "-o",
                                   str(tmp_path / "o.bvh")], 2)
    assert "above the limit of 0.5 s" in line
    monkeypatch.setenv("STEPCLI_MAX_DURATION_S", "0.7")
    assert main(["transition", A, B, "--no-db", "--duration", "0.6", "-o", str(tmp_path / "o.bvh")]) == 0


# ---------------------------------------------------------------- defect 12: FBX that reads back

def small_motion(**changes):
    motion = bvh.parse(chain_bvh(depth=3, frames=4))
    sk = motion.skeleton
    names = changes.get("names", sk.names)
    skeleton = type(sk)(names=names, parents=sk.parents, offsets=sk.offsets, channels=sk.channels,
                        end_sites=sk.end_sites)
    translations = motion.translations.copy()
    if "value" in changes:
        translations[2, 0, 1] = changes["value"]
    return Motion(skeleton, motion.rotations, translations, changes.get("frame_time", motion.frame_time))


@pytest.mark.parametrize("changes,words", [
    ({"value": 1e308}, "beyond"),
    ({"value": 3.5e38}, "beyond"),
    ({"names": ("J0", "bad\x00name", "J2")}, "NUL"),
    ({"frame_time": 1e300}, "frame time"),
    ({"frame_time": 1e-320}, "frame time"),
], ids=["value 1e308", "value 3.5e38", "NUL in a name", "frame time 1e300", "frame time 1e-320"])
def test_fbx_the_reader_could_not_read_back_is_refused_on_writing(tmp_path, changes, words):
    with pytest.raises(StepcliError, match=words):
        fbx.write(small_motion(**changes), tmp_path / "x.fbx")
    assert files(tmp_path) == []


def test_fbx_of_extreme_but_valid_values_reads_back(tmp_path):
    pytest.importorskip("pufbx", reason="pufbx not installed (make fbx, or pip install 'stepcli[fbx]')")
    motion = small_motion(value=1e9, names=("Hüfte links", "Knie\u00a02", "J2"), frame_time=1e-4)
    fbx.write(motion, tmp_path / "x.fbx")
    again = fbx.read(tmp_path / "x.fbx")
    assert again.skeleton.names == motion.skeleton.names
    assert again.num_frames == motion.num_frames and np.isclose(again.frame_time, 1e-4)
    assert np.allclose(again.translations[:, 0], motion.translations[:, 0], rtol=1e-6)


# ---------------------------------------------------------------- defect 15: modes

@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    yield
    os.umask(old)


def test_new_outputs_honour_the_umask(tmp_path, capsys, umask_027):
    assert main(transition(tmp_path, "--plot", str(tmp_path / "t.png"))) == 0, capsys.readouterr().err
    assert {name: oct((tmp_path / name).stat().st_mode & 0o777) for name in files(tmp_path)} == \
        {"t.bvh": "0o640", "t.json": "0o640", "t.png": "0o640"}


def test_a_replaced_output_keeps_its_mode(tmp_path, capsys):
    (tmp_path / "t.bvh").write_text("old")
    (tmp_path / "t.json").write_text("old")
    os.chmod(tmp_path / "t.bvh", 0o600)
    os.chmod(tmp_path / "t.json", 0o664)
    assert main(transition(tmp_path)) == 0, capsys.readouterr().err
    assert oct((tmp_path / "t.bvh").stat().st_mode & 0o777) == "0o600"
    assert oct((tmp_path / "t.json").stat().st_mode & 0o777) == "0o664"
    assert (tmp_path / "t.bvh").read_text() != "old"


# ---------------------------------------------------------------- defect 9: orphaned batch workers

def children_of(pid: int) -> list:
    """Live (not zombie) processes whose parent is ``pid``."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            state, ppid = process_state(int(entry))
            if ppid == pid and state not in (None, "Z"):
                found.append(int(entry))
    return found


def process_state(pid: int) -> tuple:
    """(state letter, parent pid) from /proc, or (None, None) once the process is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None, None
    return fields[0], int(fields[1])


def batch_jobs(folder: Path, count: int) -> Path:
    pairs = [("131_01_end", "131_02_start"), ("131_02_end", "131_03_start"), ("131_03_end", "131_01_start")]
    rows = ["a,b,output,report,no_db"] + [f"{CLIPS / a}.bvh,{CLIPS / b}.bvh,{i}.bvh,{i}.json,true"
                                          for i in range(count) for a, b in [pairs[i % 3]]]
    path = folder / "jobs.csv"
    path.write_text("\n".join(rows) + "\n")
    return path


@needs_script
@needs_proc
def test_batch_workers_stop_when_the_parent_is_killed(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([str(STEPCLI), "batch", str(batch_jobs(tmp_path, 40)), "-o", str(out), "-j", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        wait_for(lambda: any(p.endswith(".bvh") for p in files(out)), "output", proc)
        workers = children_of(proc.pid)
        assert len(workers) == 2, workers
        proc.kill()  # SIGKILL: the parent cannot clean up
        proc.wait(timeout=HANG_GUARD_S)
        wait_for(lambda: all(process_state(w)[0] in (None, "Z") for w in workers), "exit of the orphaned workers")
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # whatever of the group is left, if the test failed
        except ProcessLookupError:
            pass
    assert not [n for n in files(out) if n.startswith(".") or n.endswith(".tmp")]


# ---------------------------------------------------------------- defect 17: the races behind a flaky test

# Workers that take a moment to start: a Ctrl-C then reaches them before their handlers are set.
SLOW_WORKER_START = """
import os, sys, time
from stepcli import batch
real, marker = batch._init_worker, sys.argv.pop(1)
def slow(*args):
    open(marker + str(os.getpid()), "w").close()
    time.sleep(2)
    real(*args)
batch._init_worker = slow
from stepcli.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_ctrl_c_while_batch_workers_start_prints_no_traceback(tmp_path):
    marker = tmp_path / "started-"
    argv = [sys.executable, "-c", SLOW_WORKER_START, str(marker), "batch", str(batch_jobs(tmp_path, 6)),
            "-o", str(tmp_path / "out"), "-j", "2", "--quiet"]
    code, err = signal_when(argv, lambda: len(list(tmp_path.glob("started-*"))) == 2, signal.SIGINT, group=True)
    assert code == 130, err
    assert err.strip().splitlines() == ["stepcli: interrupted"], err


# The console script's entry while the command line is still being imported (numpy, scipy ...):
# that import signals the test, then sleeps, so the Ctrl-C surely lands inside it.
SLOW_IMPORT = """
import sys, time
marker = sys.argv.pop(1)
class Slow:
    def find_spec(self, name, path=None, target=None):
        if name == "stepcli.cli":
            open(marker, "w").close()
            time.sleep(3)
        return None
sys.meta_path.insert(0, Slow())
sys.argv[0] = "stepcli"
from stepcli.launch import entry
entry()
"""


def test_ctrl_c_while_the_command_line_is_imported_is_one_line(tmp_path):
    marker, out = tmp_path / "importing", tmp_path / "out"
    out.mkdir()
    code, err = signal_when([sys.executable, "-c", SLOW_IMPORT, str(marker), *transition(out)], marker.exists,
                            signal.SIGINT, group=True)
    assert code == 130, err
    assert err.strip().splitlines() == ["stepcli: interrupted"], err
    assert files(out) == []


# Ctrl-C landing inside an import that turns exceptions into an ImportError, as numpy's C extensions
# do in their import_array() (PyErr_Print, then "numpy._core.multiarray failed to import"): the
# import of numpy sends the process SIGINT and, should that raise there, answers with an ImportError.
CONVERTING_IMPORT = """
import os, signal, sys
class Converting:
    def find_spec(self, name, path=None, target=None):
        if name == "numpy":
            sys.meta_path.remove(self)
            try:
                os.kill(os.getpid(), signal.SIGINT)
                sum(range(100000))  # Python runs a signal's handler between bytecodes: here
            except KeyboardInterrupt:
                raise ImportError("numpy._core.multiarray failed to import") from None
        return None
sys.meta_path.insert(0, Converting())
sys.argv[0] = "stepcli"
from stepcli.launch import entry
entry()
"""


def test_ctrl_c_inside_an_import_that_converts_it_is_still_one_line(tmp_path):
    """Issue 21: Ctrl-C while numpy was importing ended in an ImportError traceback, exit 1."""
    out = tmp_path / "out"
    out.mkdir()
    done = subprocess.run([sys.executable, "-c", CONVERTING_IMPORT, *transition(out)], capture_output=True,
                          timeout=HANG_GUARD_S)
    assert done.returncode == 130, done.stderr.decode()
    assert done.stderr.decode().strip().splitlines() == ["stepcli: interrupted"]
    assert files(out) == []


# An exit handler that signals the test and sleeps: a signal arriving once the command is done.
SLOW_EXIT = """
import atexit, sys, time
marker = sys.argv.pop(1)
atexit.register(lambda: (open(marker, "w").close(), time.sleep(2)))
sys.argv[0] = "stepcli"
from stepcli.launch import entry
entry()
"""


@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_after_the_command_has_finished_changes_nothing(tmp_path, how):
    marker, out = tmp_path / "exiting", tmp_path / "out"
    out.mkdir()
    code, err = signal_when([sys.executable, "-c", SLOW_EXIT, str(marker), *transition(out)], marker.exists, how,
                            group=True)
    assert code == 0, err
    assert "Traceback" not in err and "interrupted" not in err, err
    assert files(out) == ["t.bvh", "t.json"]
