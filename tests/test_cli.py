"""Rules every command keeps: --quiet and option help everywhere, the same exit code for a missing
input, a one-line error naming the file for a missing or unwritable output folder, --step, axis names."""

import json
import os

import click
import numpy as np
import pytest

from tests.conftest import NO_LEGS_BVH, ROOT, SAMPLES
from stepcli import api, io
from stepcli.body import kinematics, skeleton
from stepcli.cli import cli, main
from stepcli.step import database
from tools import skeletons as conventions

A, B = SAMPLES / "cmu_131_01_start.bvh", SAMPLES / "cmu_131_01_end.bvh"
SMPL = ROOT / "tests" / "data" / "skeletons" / "smpl.bvh"  # Z up, metres
UNREAL = ROOT / "tests" / "data" / "skeletons" / "unreal_mannequin.bvh"  # Z up, cm


def leaf_commands(group=cli, prefix=()):
    ctx = click.Context(group)
    # list_commands/get_command, not .commands: the lazy ones are built on first use.
    for name in group.list_commands(ctx):
        command = group.get_command(ctx, name)
        if isinstance(command, click.Group):
            yield from leaf_commands(command, prefix + (name,))
        else:
            yield " ".join(prefix + (name,)), command


def test_every_subcommand_has_quiet_and_every_option_has_help():
    commands = dict(leaf_commands())
    assert len(commands) >= 13
    for name, command in commands.items():
        options = [p for p in command.params if isinstance(p, click.Option)]
        assert any("--quiet" in p.opts for p in options), f"stepcli {name} has no --quiet"
        for p in options:
            assert p.help and p.help.strip(), f"stepcli {name} {p.opts[-1]} has no help text"
        assert command.help, f"stepcli {name} has no description"
        ctx = click.Context(command, info_name=name)
        shown = command.get_help(ctx)
        assert "None" not in shown, f"stepcli {name} --help shows a None: {shown}"


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("stepcli: error: ") and err.count("\n") == 1 and "internal error" not in err, err
    return err


# Every command with its input replaced by a missing path.
MISSING = "missing-input.bvh"
MISSING_INPUTS = {
    "transition": ["transition", MISSING, str(B), "-o", "{tmp}/o.bvh"],
    "transition B": ["transition", str(A), MISSING, "-o", "{tmp}/o.bvh"],
    "steps": ["steps", MISSING, "--footprints", "L:0,0", "-o", "{tmp}/o.bvh"],
    "steps --end": ["steps", str(A), "--footprints", "L:0,0", "--end", MISSING, "-o", "{tmp}/o.bvh"],
    "inspect": ["inspect", MISSING],
    "inspect --joint-map": ["inspect", str(A), "--joint-map", MISSING],
    "convert": ["convert", MISSING, "{tmp}/o.bvh"],
    "diff": ["diff", MISSING, str(A)],
    "plot": ["plot", MISSING, "-o", "{tmp}/o.png"],
    "batch": ["batch", MISSING, "-o", "{tmp}/out"],
    "db build": ["db", "build", MISSING, "-o", "{tmp}/db"],
    "db list": ["db", "list", MISSING],
    "db show": ["db", "show", MISSING, "x"],
    "db stats": ["db", "stats", MISSING],
    "fit": ["fit", MISSING, "-o", "{tmp}/f.json"],
    "evaluate": ["evaluate", MISSING, "-o", "{tmp}/e.md"],
}


@pytest.mark.parametrize("case", sorted(MISSING_INPUTS))
def test_a_missing_input_exits_2_in_every_command(case, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = [a.format(tmp=tmp_path) for a in MISSING_INPUTS[case]]
    assert main(argv) == 2
    assert MISSING in one_line_error(capsys)
    assert sorted(os.listdir(tmp_path)) == []


# Every command that writes, with one output in a folder that does not exist.
NO_FOLDER = {
    "transition -o": ["transition", str(A), str(B), "-o", "{nodir}/o.bvh"],
    "transition --report": ["transition", str(A), str(B), "-o", "{tmp}/o.bvh", "--report", "{nodir}/r.json"],
    "transition --plot": ["transition", str(A), str(B), "-o", "{tmp}/o.bvh", "--plot", "{nodir}/p.png"],
    "steps -o": ["steps", str(A), "--footprints", "L:0,0", "-o", "{nodir}/o.bvh"],
    "steps --report": ["steps", str(A), "--footprints", "L:0,0", "-o", "{tmp}/o.bvh", "--report", "{nodir}/r.json"],
    "steps --plot": ["steps", str(A), "--footprints", "L:0,0", "-o", "{tmp}/o.bvh", "--plot", "{nodir}/p.png"],
    "convert": ["convert", str(A), "{nodir}/o.bvh"],
    "plot": ["plot", str(ROOT / "tests" / "test_cli.py"), "-o", "{nodir}/o.png"],
    "db stats --plot": ["db", "stats", "--plot", "{nodir}/s.png"],
    "fit": ["fit", str(A), "-o", "{nodir}/f.json"],
    "evaluate": ["evaluate", str(A), "-o", "{nodir}/e.md"],
}


@pytest.mark.parametrize("case", sorted(NO_FOLDER))
def test_a_missing_output_folder_is_one_line_exit_1_before_any_work(case, tmp_path, capsys):
    nodir = tmp_path / "no" / "such"
    argv = [a.format(tmp=tmp_path, nodir=nodir) for a in NO_FOLDER[case]]
    assert main(argv) == 1
    err = one_line_error(capsys)
    assert str(nodir) in err and "does not exist" in err
    assert os.listdir(tmp_path) == []  # nothing written, not even the other outputs


def test_an_unwritable_output_folder_is_one_line_exit_1(tmp_path, capsys, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if os.path.abspath(p) == str(locked) else real(p, mode))
    assert main(["transition", str(A), str(B), "-o", str(locked / "o.bvh")]) == 1
    assert "cannot write in the folder" in one_line_error(capsys)
    monkeypatch.undo()
    # Where the folder check cannot see it (root may write anywhere but /proc): the OS error, one line.
    assert main(["convert", str(A), "/proc/stepcli-cannot-write-here.bvh"]) == 1
    assert "/proc/" in one_line_error(capsys)


def test_quiet_prints_nothing_but_errors(tmp_path, capsys):
    out = tmp_path / "o.bvh"
    assert main(["transition", str(A), str(B), "-o", str(out), "--quiet"]) == 0  # this one has warnings
    assert capsys.readouterr().err == ""
    assert main(["convert", str(A), str(tmp_path / "c.bvh"), "-q"]) == 0
    assert main(["diff", str(A), str(B), "--quiet"]) == 1  # differ: said by the exit code only
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == ""
    assert main(["transition", str(A), str(B), "-o", str(out), "--quiet", "--units", "furlong"]) == 2
    assert "--units" in one_line_error(capsys)


def test_steps_plot_draws_the_steps_report(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    png, rep = tmp_path / "s.png", tmp_path / "s.json"
    assert main(["steps", str(SAMPLES / "reactidle_000_a.bvh"), "--footprints", "L:0.1,0.2;R:0.0,0.4",
                 "-o", str(tmp_path / "s.bvh"), "--report", str(rep), "--plot", str(png), "-q"]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["plot", str(rep), "-o", str(tmp_path / "again.png"), "-q"]) == 0
    assert (tmp_path / "again.png").read_bytes() == png.read_bytes()


def smpl_clips():
    motion = io.load(SMPL)
    return motion.frames(slice(0, conventions.STAND_BEFORE + 1)), motion.frames(slice(conventions.STAND_AFTER, None))


def test_step_lands_where_inspect_says_the_foot_is():
    # inspect gives the right ankle in the left foot's frame at the last frame: that --step lands there.
    from stepcli.inspect import inspect_file
    where = inspect_file(SMPL)["feet"][-1]["right_from_left"]
    a, b = smpl_clips()
    _, by_b = api.transition(a, b, db=None)
    _, by_step = api.transition(a, b, step=where, db=None)
    assert by_step["chosen"]["stepping_foot"] == "right"  # LEFT < 0: the right foot's step
    assert np.allclose(by_step["chosen"]["target"], by_b["chosen"]["target"], atol=1e-5)  # metres


def test_step_is_forward_and_left_in_the_support_foots_frame():
    a, b = smpl_clips()
    body = skeleton.find_body(a)
    _, rep = api.transition(a, b, step=(0.25, 0.0), stepping_foot="left", db=None)
    wrot, wpos = kinematics.forward(a.skeleton.parents, a.rotations[-1], a.translations[-1])
    relative = database.relative_target(body, wrot, wpos, "right", np.asarray(rep["chosen"]["target"]))
    assert np.allclose(relative * body.leg_length, [0.25, 0.0], atol=1e-6)  # metres (SMPL is in m); 6 decimals


@pytest.mark.parametrize("args, words", [
    (["--step", "0.3,0"], "--stepping-foot left or right"),
    (["--step", "0.3,0.1", "--foot", "1,2"], "not both"),
    (["--step", "forward"], "FORWARD,LEFT"),
])
def test_step_usage_errors(args, words, tmp_path, capsys):
    assert main(["transition", str(A), str(B), "-o", str(tmp_path / "o.bvh"), *args]) == 2
    assert words in one_line_error(capsys)


def test_errors_on_a_z_up_clip_name_its_floor_axes_and_give_metres(tmp_path, capsys):
    assert main(["transition", str(UNREAL), str(UNREAL), "-o", str(tmp_path / "o.bvh"), "--foot", "500,0",
                 "--max-steps", "1", "--no-db"]) == 1
    err = one_line_error(capsys)
    assert "X,Y" in err and str(UNREAL) in err
    assert " m (" in err and " cm)" in err  # metres first, then the file's unit
    help_text = next(p.help for p in cli.commands["transition"].params if p.name == "foot")
    assert "X,Z on a Y-up clip, X,Y on a Z-up one" in help_text


def test_errors_name_the_file(tmp_path, capsys):
    chain = tmp_path / "chain.bvh"
    chain.write_text(NO_LEGS_BVH)
    for argv in (["transition", str(chain), str(chain), "-o", str(tmp_path / "o.bvh")],
                 ["steps", str(chain), "--footprints", "L:0,0", "-o", str(tmp_path / "o.bvh")]):
        assert main(argv) == 1
        err = one_line_error(capsys)
        assert str(chain) in err and "cannot find the legs" in err
    joint_map = tmp_path / "map.json"
    joint_map.write_text(json.dumps({"left_foot": "LeftAnkle"}))
    assert main(["transition", str(A), str(B), "-o", str(tmp_path / "o.bvh"), "--joint-map", str(joint_map)]) == 1
    err = one_line_error(capsys)
    assert str(joint_map) in err and "'left_foot'" in err


def test_batch_jobs_take_step_as_the_command_line_does(tmp_path, capsys):
    a, b = smpl_clips()
    io.save(a, tmp_path / "a.bvh")
    io.save(b, tmp_path / "b.bvh")
    (tmp_path / "jobs.csv").write_text("a,b,output,report,step,stepping_foot,no_db\n"
                                       "a.bvh,b.bvh,o.bvh,o.json,\"0.25,0\",left,true\n")
    assert main(["batch", str(tmp_path / "jobs.csv"), "-o", str(tmp_path / "out"), "-j", "1", "-q"]) == 0
    assert main(["transition", str(tmp_path / "a.bvh"), str(tmp_path / "b.bvh"), "-o", str(tmp_path / "c.bvh"),
                 "--report", str(tmp_path / "c.json"), "--step", "0.25,0", "--stepping-foot", "left", "--no-db",
                 "-q"]) == 0
    batch_report = json.loads((tmp_path / "out" / "o.json").read_text())
    assert batch_report["inputs"]["step"] == [0.25, 0.0]
    assert batch_report["chosen"]["target"] == json.loads((tmp_path / "c.json").read_text())["chosen"]["target"]


def test_transition_takes_the_timing_from_the_user(tmp_path, capsys):
    # Issue 20: --timings T1:T2 on transition, as steps has; the report says where it came from.
    out, rep = tmp_path / "o.bvh", tmp_path / "o.json"
    assert main(["transition", str(A), str(B), "-o", str(out), "--report", str(rep), "--duration", "0.8",
                 "--timings", "0.2:0.55", "-q"]) == 0
    timings = json.loads(rep.read_text())["chosen"]["timings"]
    assert (timings["t1"], timings["t2"], timings["source"]) == (pytest.approx(0.2), pytest.approx(0.55), "given")
    assert main(["transition", str(A), str(B), "-o", str(out), "--report", str(rep), "-q"]) == 0
    assert json.loads(rep.read_text())["chosen"]["timings"]["source"].startswith("read from the clips")
    for bad in ("0.5:0.2", "0.2:0.9", "x:0.3", "0.2"):
        capsys.readouterr()
        assert main(["transition", str(A), str(B), "-o", str(tmp_path / "bad.bvh"), "--duration", "0.8",
                     "--timings", bad]) == 2
        err = capsys.readouterr().err
        assert "--timings" in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / "bad.bvh").exists()
