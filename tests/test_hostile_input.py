"""Hostile input, round 3 (issue 22): what an adversarial pass found on the new commands, one test (or
a few) per defect; docs/reliability.md lists them. Items 1 and 16a are in tests/test_database.py, item 2
in tests/test_com_path.py, tests/test_contacts.py, tests/test_convert.py and tests/test_output_safety.py,
item 3 in tests/test_batch_cluster.py.

Inputs are the bundled sample clips and a copy of the bundled step database, so nothing here skips.
"""

import json
import shutil
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from stepcli import api, io
from stepcli.cli import main
from stepcli.db import store
from stepcli.errors import StepcliError

from .conftest import ROOT, SAMPLES

A, B = str(SAMPLES / "cmu_131_01_start.bvh"), str(SAMPLES / "cmu_131_01_end.bvh")


def run(capsys, *argv) -> tuple:
    """(exit code, stderr lines) of ``stepcli ARGV`` in this process."""
    code = main([str(a) for a in argv])
    return code, capsys.readouterr().err.strip().splitlines()


def one_line(capsys, argv, code: int, *wanted) -> str:
    """Run ``argv``; it must exit ``code`` with one stderr line holding each of ``wanted``."""
    got, err = run(capsys, *argv)
    assert got == code and len(err) == 1, (got, err)
    assert err[0].startswith("stepcli: error: ") and "internal error" not in err[0], err
    for text in wanted:
        assert text in err[0], err
    return err[0]


# ---------------------------------------------------------------- a copied step database

def database(tmp_path: Path, change=None, keep: int | None = 1, index_change=None) -> Path:
    """The bundled step database copied to ``tmp_path / "db"``, its index cut to the first ``keep``
    examples (None: all), ``change(example)`` applied to the first, ``index_change(index)`` to the whole."""
    folder = tmp_path / "db"
    shutil.copytree(store.default_path(), folder)
    index = json.loads((folder / "index.json").read_text())
    if keep is not None:
        index["examples"] = index["examples"][:keep]
    if change is not None:
        change(index["examples"][0])
    if index_change is not None:
        index_change(index)
    (folder / "index.json").write_text(json.dumps(index))
    api.forget_databases()
    return folder


def first_side(folder: Path) -> str:
    return json.loads((folder / "index.json").read_text())["examples"][0]["side"]


# ---------------------------------------------------------------- 4: an example's timings and the limits

@pytest.mark.parametrize("timings", [[0, 100, 200, 300], [0, 1, 2, 1e5], [0, 1, 2, 1e300]])
def test_an_example_duration_beyond_the_limit_is_refused(tmp_path, capsys, timings):
    """A database example's timings [0,100,200,300] wrote a 300 s, 7,201-frame transition (exit 0);
    1e5 ended in MemoryError, 1e300 in ValueError. The duration an example gives obeys --duration's
    limit: the index is refused on loading, naming the example and the limit."""
    def long(example):
        example["timings"], example["duration"] = timings, timings[3]
    folder = database(tmp_path, long)
    out = tmp_path / "t.bvh"
    one_line(capsys, ["transition", A, B, "--db", folder, "--stepping-foot", first_side(folder), "-o", out], 1,
             "index.json: example 0", "above the limit of 60 s", "STEPCLI_MAX_DURATION_S")
    assert not out.exists()


def test_an_example_duration_over_the_frame_limit_at_a_clips_rate_is_refused(tmp_path, capsys):
    """An example of 50 s is within the duration limit, but at 2.5 kHz it asks 125,001 frames: refused
    like a --duration of 50 s would be (the frame limit), naming the example, before the work."""
    from stepcli.convert import resample

    def long(example):
        example["timings"], example["duration"] = [0.0, 20.0, 30.0, 50.0], 50.0
    folder = database(tmp_path, long)
    fast = tmp_path / "a_2500.bvh"
    io.save(resample(io.load(A), 2500.0), fast)
    out = tmp_path / "t.bvh"
    one_line(capsys, ["transition", fast, fast, "--db", folder, "--stepping-foot", first_side(folder), "-o", out], 2,
             "the step example", "50 s is 125,001 frames", "STEPCLI_MAX_SYNTH_FRAMES")
    assert not out.exists()


@pytest.mark.parametrize("timings, wanted", [([0, 2, 1, 3], "are not increasing"),
                                             ([1, 1, 1, 1], "are not increasing")])
def test_example_timings_that_are_not_a_step_are_refused_naming_them(tmp_path, capsys, timings, wanted):
    """Issue 22 item 12: bad timings said "--duration must be positive, not None"."""
    def bad(example):
        example["timings"] = timings
    folder = database(tmp_path, bad)
    message = one_line(capsys, ["transition", A, B, "--db", folder, "-o", tmp_path / "t.bvh"], 1, wanted)
    assert "--duration" not in message


# ---------------------------------------------------------------- 6: joint maps

def joint_map(tmp_path: Path, change=None, text=None) -> Path:
    """The sample clip's own joint map (its template), changed; or ``text`` as the file."""
    path = tmp_path / "map.json"
    if text is None:
        parts = json.loads(api_template())
        change(parts)
        text = json.dumps(parts)
    path.write_text(text)
    return path


def api_template() -> str:
    from stepcli import inspect as inspect_mod

    return inspect_mod.joint_map_template(A)


def both_hips(parts):
    parts["left_hip"] = parts["right_hip"] = "Hips"


def toe_is_ankle(parts):
    parts["left_toe"] = parts["left_ankle"]


def ankle_above_knee(parts):
    parts["left_knee"], parts["left_ankle"] = parts["left_ankle"], parts["left_knee"]


def hip_is_pelvis(parts):
    parts.clear()
    parts["left_hip"] = "Hips"


BAD_MAPS = [pytest.param(both_hips, "'Hips' is both", id="both-hips-Hips"),
            pytest.param(toe_is_ankle, "'LeftAnkle' is both left_ankle and left_toe", id="toe-is-ankle"),
            pytest.param(ankle_above_knee, "not one chain down the leg", id="ankle-above-knee"),
            pytest.param(hip_is_pelvis, "'Hips' would be both the pelvis and the left hip", id="hip-is-pelvis")]


@pytest.mark.parametrize("change, wanted", BAD_MAPS)
@pytest.mark.parametrize("command", ["inspect", "transition", "steps", "view", "sheet", "db build"])
def test_a_joint_map_giving_a_joint_two_roles_or_a_broken_leg_is_refused_everywhere(tmp_path, capsys, change, wanted,
                                                                                  command):
    """Issue 22 item 6: a map putting both hips on `Hips` was accepted (final foot error 503 mm, support
    slide 256 mm, exit 0), and inspect showed maps that transition refused. Every command refuses them,
    with one line naming the map (exit 1), and writes nothing."""
    pytest.importorskip("matplotlib") if command == "sheet" else None
    mapping = joint_map(tmp_path, change)
    out = tmp_path / "out"
    out.mkdir()
    argv = {"inspect": ["inspect", A],
            "transition": ["transition", A, B, "-o", out / "t.bvh", "--report", out / "t.json"],
            "steps": ["steps", A, "--footprints", "L:8,-31", "-o", out / "s.bvh"],
            "view": ["view", A, "-o", out / "p.html"],
            "sheet": ["sheet", A, "-o", out / "s.png"],
            "db build": ["db", "build", SAMPLES, "-o", out / "db"]}[command]
    if command == "db build" and change in (ankle_above_knee, hip_is_pelvis):
        # A map read well that does not fit a source's skeleton: each is skipped, saying why; none is left.
        code, err = run(capsys, *argv, "--joint-map", mapping)
        assert code == 1 and len([line for line in err if wanted in line]) == 2, err
        assert "none of the 4 source files" in err[-1] and not [line for line in err if "internal error" in line]
        return
    one_line(capsys, [*argv, "--joint-map", mapping], 1, "map.json", wanted)
    assert list(out.iterdir()) == []


def test_duplicate_keys_in_json_are_an_error_not_the_last_value(tmp_path, capsys):
    """A joint map `{"pelvis": "Hips", "pelvis": "Spine"}` was read as its last value, silently."""
    mapping = joint_map(tmp_path, text='{"left_ankle": "LeftAnkle", "left_ankle": "LeftToe"}')
    one_line(capsys, ["inspect", A, "--joint-map", mapping], 1, "map.json", "'left_ankle' appears twice")
    jobs = tmp_path / "jobs.json"
    jobs.write_text(json.dumps([{"a": A, "b": B, "output": "x.bvh"}])[:-2] + ', "output": "y.bvh"}]')
    one_line(capsys, ["batch", jobs, "-o", tmp_path / "out"], 2, "jobs.json", "'output' appears twice")


def test_a_foot_ending_off_its_target_is_an_error_not_a_line_in_the_report():
    """A final foot error over 1 mm never passes silently: with a Body whose legs are wrong (both hips
    the pelvis, as the both-hips map made them) the step ended 516 mm off its target with exit 0, the
    miss only a number in the summary. It is an error naming the miss."""
    a, b = io.load(A), io.load(B)
    body = api.body_of(a)
    bad = replace(body, legs={side: replace(leg, hip=body.pelvis, thigh=()) for side, leg in body.legs.items()})
    with pytest.raises(StepcliError, match=r"the left foot ends \d+ mm from its target, beyond 1 mm"):
        api.transition(a, b, body=bad, stepping_foot="left")


# ---------------------------------------------------------------- 9: malformed report fields

def report_with(tmp_path: Path, change, concat=False) -> tuple:
    """(clip, report) of a sample transition, the report changed by ``change(report)``."""
    clip, path = tmp_path / "t.bvh", tmp_path / "t.json"
    assert main(["transition", A, B, "-o", clip, "--report", path, "-q"] + (["--concat"] if concat else [])) == 0
    rep = json.loads(path.read_text())
    change(rep)
    path.write_text(json.dumps(rep))
    return clip, path


def set_concat_list(rep):
    rep["concat"] = []


def set_concat_text(rep):
    rep["concat"] = "x"


def set_time_huge(rep):
    rep["per_frame"]["time"][3] = 10 ** 400


def set_target_huge(rep):
    rep["chosen"]["target"] = [1e308, 0.0, 0.0]


def set_units_huge(rep):
    rep["units"]["metres_per_unit"] = 1e300


def set_units_integer_huge(rep):
    rep["units"]["metres_per_unit"] = 10 ** 400


@pytest.mark.parametrize("change, wanted", [
    (set_concat_list, "concat must be an object"), (set_concat_text, "concat must be an object"),
    (set_time_huge, "per_frame.time is not numbers"), (set_target_huge, "chosen.target holds a number beyond"),
    (set_units_huge, "metres_per_unit 1e+300 m per unit is outside"),
    (set_units_integer_huge, "the report's units are missing or malformed")])
@pytest.mark.parametrize("command", ["view", "sheet"])
def test_malformed_report_fields_are_one_line_naming_the_report(tmp_path, capsys, change, wanted, command):
    """`concat` as a list or a string, `per_frame.time` holding 10**400 (and numbers no floats hold,
    or 1e300 metres per unit) ended in internal AttributeError or OverflowError."""
    pytest.importorskip("matplotlib") if command == "sheet" else None
    clip, rep = report_with(tmp_path, change, concat=change in (set_concat_list, set_concat_text))
    out = tmp_path / ("page.html" if command == "view" else "sheet.png")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy RuntimeWarning on the way either
        one_line(capsys, [command, clip, "--report", rep, "-o", out], 1, "t.json", wanted)
    assert not out.exists()


def test_a_steps_report_whose_plan_is_a_list_is_one_line(tmp_path, capsys):
    clip, path = tmp_path / "s.bvh", tmp_path / "s.json"
    assert main(["steps", A, "--footprints", "L:8,-31;R:7,-28", "-o", clip, "--report", path, "-q"]) == 0
    rep = json.loads(path.read_text())
    rep["plan"] = [1, 2]
    path.write_text(json.dumps(rep))
    one_line(capsys, ["view", clip, "--report", path, "-o", tmp_path / "p.html"], 1, "s.json",
             "plan must be an object")


# ---------------------------------------------------------------- 10: units outside human sense

@pytest.mark.parametrize("argv", [
    ["view", A, "-o", "{out}/p.html", "--units", "1e300"],
    ["sheet", A, "-o", "{out}/s.png", "--units", "1e30"],
    ["transition", A, B, "-o", "{out}/t.bvh", "--units", "1e-300"],
    ["steps", A, "--footprints", "L:8,-31", "-o", "{out}/s.bvh", "--units", "1e-300"],
    ["inspect", A, "--units", "1e300"],
])
def test_units_outside_human_sense_are_refused_up_front(tmp_path, capsys, argv):
    """`view --units 1e300`, `sheet --units 1e30`, `--units 1e-300` on transition/steps ended in
    internal ValueError or OverflowError, or numpy RuntimeWarnings: a unit beyond a micrometre to a
    kilometre is bad usage (exit 2), one line."""
    pytest.importorskip("matplotlib") if argv[0] == "sheet" else None
    (tmp_path / "out").mkdir()
    argv = [a.replace("{out}", str(tmp_path / "out")) for a in argv]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        one_line(capsys, argv, 2, "--units", "m per unit is outside the units captures have")
    assert list((tmp_path / "out").iterdir()) == []


# ---------------------------------------------------------------- 11-13: step database indexes

@pytest.mark.parametrize("command", [["db", "list"], ["db", "show", "{db}", "x"], ["db", "stats"]])
def test_a_database_joint_map_that_is_not_an_object_is_one_line(tmp_path, capsys, command):
    """`"joint_map": [1]` in index.json made `db list/show/stats` exit with internal error: TypeError."""
    def bad(index):
        index["joint_map"] = [1]
    folder = database(tmp_path, index_change=bad)
    argv = [str(folder) if a == "{db}" else a for a in command]
    argv = argv if "{db}" in command else [*argv, folder]
    one_line(capsys, argv, 1, "index.json", "'joint_map' must be an object")


def test_a_database_unit_of_zero_names_the_database_not_units(tmp_path, capsys):
    """A database with metres_per_unit 0 said "--units must be positive", though no --units was given."""
    def zero(example):
        example["metres_per_unit"] = 0
    folder = database(tmp_path, zero)
    message = one_line(capsys, ["transition", A, B, "--db", folder, "-o", tmp_path / "t.bvh"], 1,
                       "index.json: example 0", "metres_per_unit")
    assert "--units" not in message


def test_a_database_clip_that_is_a_device_is_not_called_missing(tmp_path, capsys):
    """A database file that is /dev/zero was reported as "missing"."""
    folder = database(tmp_path)
    clip = folder / json.loads((folder / "index.json").read_text())["examples"][0]["file"]
    clip.unlink()
    clip.symlink_to("/dev/zero")
    message = one_line(capsys, ["db", "list", folder], 1, "is not a regular file")
    assert "missing" not in message


@pytest.mark.parametrize("field, name", [("file", "../outside.bvh"), ("file", "{abs}"), ("file", "sub/x.bvh"),
                                         ("licences", "../outside.txt"), ("licences", "/etc/passwd")])
def test_database_paths_leading_outside_its_folder_are_refused(tmp_path, capsys, field, name):
    """Example paths in index.json could point outside the database folder (`../`, absolute), and
    they were read. A file the index names must be a file in its folder (symlinks leading out too)."""
    outside = tmp_path / "outside.bvh"
    shutil.copyfile(A, outside)
    (tmp_path / "outside.txt").write_text("LICENSE: CC0\n")
    name = name.replace("{abs}", str(outside))

    def point(index):
        if field == "file":
            index["examples"][0]["file"] = name
        else:
            index["licences"] = [name]
    folder = database(tmp_path, index_change=point)
    (folder / "sub").mkdir()
    shutil.copyfile(A, folder / "sub" / "x.bvh")
    one_line(capsys, ["transition", A, B, "--db", folder, "-o", tmp_path / "t.bvh"], 1,
             "is not a file inside the database folder")


def test_a_database_clip_symlinked_out_of_its_folder_is_refused(tmp_path, capsys):
    folder = database(tmp_path)
    clip = folder / json.loads((folder / "index.json").read_text())["examples"][0]["file"]
    shutil.move(clip, tmp_path / "elsewhere.bvh")
    clip.symlink_to(tmp_path / "elsewhere.bvh")
    one_line(capsys, ["db", "list", folder], 1, "is not a file inside the database folder")


def test_resume_with_a_manifest_that_is_a_folder_names_it(tmp_path, capsys):
    """`--resume` with manifest.jsonl as a folder said "error: 3: Is a directory"."""
    jobs = tmp_path / "jobs.csv"
    jobs.write_text(f"a,b,output\n{A},{B},t.bvh\n")
    (tmp_path / "out" / "manifest.jsonl").mkdir(parents=True)
    one_line(capsys, ["batch", jobs, "-o", tmp_path / "out", "--resume"], 1, "manifest.jsonl", "is a folder")


def test_the_bundled_database_still_loads():
    db = api.load_database(store.default_path())
    assert len(db.examples) > 10 and all(np.isfinite(e.timings).all() for e in db.examples)
    assert ROOT.exists()


# ---------------------------------------------------------------- 5 and 8: two commands, one folder

HANG_GUARD_S = 120  # only stops a hung test; nothing is asserted about time

# A stepcli whose batch jobs wait until the file RELEASE exists (so the batch is surely running while the
# test starts another), having written the file STARTED.
WAITING_JOBS = """
import os, sys, time
from stepcli import batch
started, release = sys.argv.pop(1), sys.argv.pop(1)
real = batch.run_job
def waiting(job):
    open(started, "a").close()
    deadline = time.monotonic() + 120
    while not os.path.exists(release) and time.monotonic() < deadline:
        time.sleep(0.01)
    return real(job)
batch.run_job = waiting
from stepcli.cli import main
sys.exit(main(sys.argv[1:]))
"""


def wait_for_file(path: Path, proc) -> None:
    import time

    deadline = time.monotonic() + HANG_GUARD_S
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, f"hung: no {path.name}"
        time.sleep(0.01)


def test_a_second_batch_into_a_running_batchs_folder_is_refused(tmp_path):
    """Issue 22 item 5: two batches into one OUTDIR both exited 0; 23 of the slow one's 60 files held the
    fast one's output, though its manifest said `ok`, and --resume then kept them. A batch holds its
    OUTDIR: a second one is refused with one line (exit 1) and changes nothing, and the first one's
    files are its own."""
    import subprocess
    import sys

    clips = ROOT / "examples" / "clips"
    rows = ["a,b,output,report,no_db,duration"] + [
        f"{clips / '131_01_end.bvh'},{clips / '131_02_start.bvh'},j{i}.bvh,j{i}.json,true,{d}"
        for i, d in enumerate((0.8, 0.9, 1.0))]
    slow, fast = tmp_path / "slow.csv", tmp_path / "fast.csv"
    slow.write_text("\n".join(rows) + "\n")
    fast.write_text("\n".join(r.replace(",0.8", ",0.6").replace(",0.9", ",0.6").replace(",1.0", ",0.6")
                              for r in rows) + "\n")
    out, started, release = tmp_path / "out", tmp_path / "started", tmp_path / "release"
    first = subprocess.Popen([sys.executable, "-c", WAITING_JOBS, str(started), str(release), "batch", str(slow),
                              "-o", str(out), "-j", "1", "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        wait_for_file(started, first)
        second = subprocess.run([sys.executable, "-m", "stepcli", "batch", str(fast), "-o", str(out), "-j", "1"],
                                capture_output=True, text=True, timeout=HANG_GUARD_S)
        release.touch()
        _, first_err = first.communicate(timeout=HANG_GUARD_S)
    finally:
        if first.poll() is None:
            first.kill()
    err = second.stderr.strip().splitlines()
    assert second.returncode == 1 and len(err) == 1, second.stderr
    assert "another stepcli batch is writing into this folder" in err[0]
    assert first.returncode == 0, first_err
    for i, duration in enumerate((0.8, 0.9, 1.0)):
        rep = json.loads((out / f"j{i}.json").read_text())
        assert rep["chosen"]["duration"] == pytest.approx(duration, abs=0.01)
        assert io.load(out / f"j{i}.bvh").num_frames == rep["chosen"]["frames"]["count"]


# A stepcli that stops after its first rename into place until the file RELEASE exists, having written
# the file RENAMED: a second command runs its whole write meanwhile.
PAUSED_COMMIT = """
import os, sys, time
from stepcli.io import atomic
renamed, release = sys.argv.pop(1), sys.argv.pop(1)
real = os.replace
def paused(src, dst):
    real(src, dst)
    if not os.path.exists(renamed):
        open(renamed, "w").close()
        deadline = time.monotonic() + 120
        while not os.path.exists(release) and time.monotonic() < deadline:
            time.sleep(0.01)
atomic.os.replace = paused
from stepcli.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_two_transitions_writing_one_clip_and_report_leave_both_from_one_run(tmp_path):
    """Issue 22 item 8: two `transition -o same.bvh --report same.json` at once left, in 4 of 12 rounds,
    the clip of one and the report of the other. Made certain here: the first stops between its two
    renames while the second writes everything; the second's renames wait for the first's, so the
    clip and the report come from one run (the second)."""
    import subprocess
    import sys

    out, renamed, release = tmp_path / "out", tmp_path / "renamed", tmp_path / "release"
    out.mkdir()

    def argv(duration):
        return ["transition", A, B, "--duration", duration, "-o", str(out / "t.bvh"), "--report", str(out / "t.json")]
    first = subprocess.Popen([sys.executable, "-c", PAUSED_COMMIT, str(renamed), str(release), *argv("0.8")],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        wait_for_file(renamed, first)
        second = subprocess.Popen([sys.executable, "-m", "stepcli", *argv("1.2"), "-q"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        # Once the second has written its temporary files it is at its renames: let the first go on.
        wait_for_file_count(out, 4, second)
        release.touch()
        assert second.wait(timeout=HANG_GUARD_S) == 0, second.communicate()
        assert first.wait(timeout=HANG_GUARD_S) == 0, first.communicate()
    finally:
        for proc in (first, second):
            if proc.poll() is None:
                proc.kill()
    rep = json.loads((out / "t.json").read_text())
    assert io.load(out / "t.bvh").num_frames == rep["chosen"]["frames"]["count"]
    assert rep["chosen"]["duration"] == pytest.approx(1.2, abs=0.01)  # the second's, renamed last
    assert sorted(p.name for p in out.iterdir()) == ["t.bvh", "t.json"]


def wait_for_file_count(folder: Path, count: int, proc) -> None:
    """Until ``folder`` holds ``count`` entries (the first's renamed clip and temporary report,
    the second's two temporary files), or ``proc`` ends."""
    import time

    deadline = time.monotonic() + HANG_GUARD_S
    while len(list(folder.iterdir())) < count and proc.poll() is None:
        assert time.monotonic() < deadline, "hung: the second command wrote no files"
        time.sleep(0.005)


# ---------------------------------------------------------------- 7: a viewer page's size

def test_a_view_page_is_bounded_every_kth_frame_and_says_so(tmp_path, capsys, monkeypatch):
    """Issue 22 item 7: `view` with 12 clips of 100k frames wrote a 750 MB page (3.4 GB to write it) and
    reported success; Chromium failed on it (`Unexpected end of JSON input`). The page's motion is
    bounded (STEPCLI_MAX_PAGE_MB, shared by the clips): beyond it a clip shows every k-th frame, the
    page and the command say so. Here at 0.5 MB, three 2 kHz clips."""
    from stepcli.convert import resample

    from .test_view import page_data

    clip = tmp_path / "b_2khz.bvh"
    io.save(resample(io.load(B), 2000.0), clip)
    frames = io.load(clip).num_frames
    monkeypatch.setenv("STEPCLI_MAX_PAGE_MB", "0.5")
    page = tmp_path / "p.html"
    code, err = run(capsys, "view", clip, clip, clip, "-o", page)
    assert code == 0 and len(err) == 4 and all(line.startswith("stepcli: warning: ") for line in err[:3]), err
    assert "frame shown" in err[0] and "STEPCLI_MAX_PAGE_MB" in err[0]
    data = page_data(page.read_text())
    motion = sum(len(c[k]["b64"]) for c in data["clips"] for k in ("points", "com") if c[k])
    assert motion <= 0.5e6, motion
    for shown in data["clips"]:
        step = round(shown["frameTime"] * 2000.0)
        assert step > 1 and shown["frames"] == -(-frames // step) and "frame shown" in shown["note"]
    monkeypatch.delenv("STEPCLI_MAX_PAGE_MB")
    assert main(["view", str(clip), "-o", str(tmp_path / "whole.html"), "-q"]) == 0  # within the bound: whole
    assert page_data((tmp_path / "whole.html").read_text())["clips"][0]["frames"] == frames


def test_a_clip_shown_every_kth_frame_keeps_its_report_on_the_frames_shown(tmp_path):
    """The report's paths of a clip shown every k-th frame are those of the frames kept."""
    from stepcli import scene

    clip, rep = report_with(tmp_path, lambda r: None, concat=True)
    full = scene.load_clips([clip], [rep])[0]
    for stride in (2, 3, 7):
        part, shown = full.parts[0], scene.within(full, scene.values_of(full) / stride)
        assert shown.frame_step == stride and shown.num_frames == -(-full.num_frames // stride)
        np.testing.assert_array_equal(shown.points, full.points[::stride])
        kept = shown.parts[0]
        for k in range(kept.frames):
            frame = (kept.first + k) * stride  # the clip frame shown
            np.testing.assert_array_equal(kept.achieved_foot[k], part.achieved_foot[frame - part.first])


# ---------------------------------------------------------------- 15: terminal escapes on stdout

def test_diff_and_db_listings_escape_names_from_files(tmp_path, capsys):
    """`diff` printed a joint name's raw OSC and BEL to stdout (inspect escaped it); so did `db list` and
    `db show` with names from an index."""
    evil = "Left\x1b]0;owned\x07Hip"
    clip = tmp_path / "evil.bvh"
    clip.write_text(Path(A).read_text().replace("JOINT LeftHip", f"JOINT {evil}", 1))
    assert main(["diff", str(clip), A]) == 1
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\x07" not in out and "Left\\x1b]0;owned\\x07Hip" in out

    def rename(example):
        example["name"] = f"step-{evil}"
    folder = database(tmp_path, rename)
    for argv in (["db", "list", folder], ["db", "show", folder, f"step-{evil}"]):
        assert main([str(a) for a in argv]) == 0
        out = capsys.readouterr().out
        assert "\x1b" not in out and "\x07" not in out and "\\x1b" in out, argv


# ---------------------------------------------------------------- 16: stricter numbers

@pytest.mark.parametrize("argv", [
    ["steps", A, "--footprints", "L:١,2", "-o", "{out}/s.bvh"],
    ["steps", A, "--footprints", "L:8,-31@٩٠", "-o", "{out}/s.bvh"],
    ["steps", A, "--footprints", "L:８,-31", "-o", "{out}/s.bvh"],
    ["steps", A, "--footprints", "L:8,-31", "--durations", "١", "-o", "{out}/s.bvh"],
    ["transition", A, B, "--foot", "١,2", "-o", "{out}/t.bvh"],
    ["transition", A, B, "--duration", "٠.٨", "-o", "{out}/t.bvh"],
    ["transition", A, B, "--facing", "1_0", "-o", "{out}/t.bvh"],
])
def test_numbers_are_plain_ascii_decimals(tmp_path, capsys, argv):
    """Issue 22 item 16: `--footprints "L:١,2"` (Arabic-Indic digits) was read as 1,2: Python's float()
    takes any Unicode digit and `1_0`. Numbers given to the commands are plain ASCII decimals, as the
    BVH reader's already were: anything else is bad usage."""
    (tmp_path / "out").mkdir()
    one_line(capsys, [a.replace("{out}", str(tmp_path / "out")) for a in argv], 2)
    assert list((tmp_path / "out").iterdir()) == []


def test_a_jobs_file_number_is_a_plain_ascii_decimal(tmp_path, capsys):
    jobs = tmp_path / "jobs.csv"
    jobs.write_text(f"a,b,output,duration\n{A},{B},t.bvh,١\n")
    one_line(capsys, ["batch", jobs, "-o", tmp_path / "out"], 2, "duration must be a number")


# ---------------------------------------------------------------- 14: the API's edge

@pytest.fixture(scope="module")
def clips():
    a, b = io.load(A), io.load(B)
    return a, b, api.body_of(a)


API_CALLS = [
    ("steps(a, [])", lambda a, b, body: api.steps(a, []), "prints must be"),
    ("steps(a, 5)", lambda a, b, body: api.steps(a, 5), "prints must be"),
    ("steps durations", lambda a, b, body: api.steps(a, "L:8,-31", durations=["x"]), "durations must be"),
    ("steps from_frame", lambda a, b, body: api.steps(a, "L:8,-31", from_frame=1.5), "from_frame must be"),
    ("steps end", lambda a, b, body: api.steps(a, "L:8,-31", end="x"), "end must be a Motion"),
    ("steps timings", lambda a, b, body: api.steps(a, "L:8,-31", timings=[(0.5, 0.2)]), "timings 0.5:0.2: lift-off and landing must"),
    ("facing='x'", lambda a, b, body: api.transition(a, b, facing="x"), "facing must be"),
    ("from_frame=1.5", lambda a, b, body: api.transition(a, b, from_frame=1.5), "from_frame must be"),
    ("step=[1,2,3]", lambda a, b, body: api.transition(a, b, step=[1, 2, 3]), "step must be 2"),
    ("db=5", lambda a, b, body: api.transition(a, b, db=5), "db must be"),
    ("body='x'", lambda a, b, body: api.transition(a, b, body="x"), "body must be a Body"),
    ("a='x'", lambda a, b, body: api.transition("x", b), "a must be a Motion"),
    ("one_line_summary({})", lambda a, b, body: api.one_line_summary({}), "one_line_summary needs a report"),
    ("target=(1,)", lambda a, b, body: api.transition(a, b, target=(1,)), "target must be 2"),
    ("max_steps=0", lambda a, b, body: api.transition(a, b, max_steps=0), "max_steps must be at least 1"),
    ("duration=True", lambda a, b, body: api.transition(a, b, duration=True), "duration must be a finite number"),
    ("TransitionOptions(duration='x')", lambda a, b, body: api.TransitionOptions(duration="x"), "duration must be"),
    ("timings=(0.5, 0.2)", lambda a, b, body: api.transition(a, b, timings=(0.5, 0.2)), "timings 0.5:0.2: lift-off"),
    ("timings=(1,)", lambda a, b, body: api.transition(a, b, timings=(1,)), "timings must be 2 finite numbers"),
    ("stepping_foot='x'", lambda a, b, body: api.transition(a, b, stepping_foot="x"), "stepping_foot must be"),
    ("an unknown option", lambda a, b, body: api.transition(a, b, durration=1.0), "no option 'durration'"),
    ("concat='yes'", lambda a, b, body: api.transition(a, b, concat="yes"), "concat must be True or False"),
    ("body_of('x')", lambda a, b, body: api.body_of("x"), "motion must be a Motion"),
    ("body_of joint_map=5", lambda a, b, body: api.body_of(a, joint_map=5), "joint_map must be"),
    ("target_of_step 'x'", lambda a, b, body: api.target_of_step(a, body, "x", "auto"), "step must be 2"),
    ("view_files(5)", lambda a, b, body: api.view_files(5, "p.html"), "clips must be a list"),
    ("sheet_files frames='x'", lambda a, b, body: api.sheet_files([A], "s.png", frames="x"), "frames must be"),
    ("load_database(5)", lambda a, b, body: api.load_database(5), "db must be"),
    ("build_database(5)", lambda a, b, body: api.build_database(5, "db"), "sources must be a list"),
    ("stance_warnings frame", lambda a, b, body: api.stance_warnings(a, body, 10 ** 6, "A"), "frame must be"),
]


@pytest.mark.parametrize("call, expected", [pytest.param(c, e, id=name) for name, c, e in API_CALLS])
def test_the_api_refuses_wrong_types_and_values_naming_the_parameter(clips, tmp_path, monkeypatch, call, expected):
    """Issue 22 item 14: 26 of 42 calls with wrong types raised raw TypeError, ValueError, IndexError or
    AttributeError from deep inside (`steps(a, [])`: "need at least one array to concatenate"), and
    `target=(1,)` became [1, 1], `max_steps=0`, `duration=True` and `TransitionOptions(duration='x')`
    were taken. docs/api.md promises StepcliError: each is one, a usage error naming the parameter."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(StepcliError) as caught:
        call(*clips)
    assert caught.value.exit_code == 2 and expected in str(caught.value) and "\n" not in str(caught.value)
    assert list(tmp_path.iterdir()) == []
