"""The ``stepcli`` command line: parses options, calls :mod:`stepcli.api`, prints.

No algorithm lives here. Exit codes: 0 success, 1 bad data (a malformed file,
an impossible request on these clips, a diff over tolerance), 2 bad usage,
130 interrupted. Errors are one line on stderr, never a traceback (set
``STEPCLI_DEBUG=1`` to see one for an internal error).
"""

import math
import os
import signal
import sys
import threading

import click

import numpy as np

from . import __version__, api, batch, dbstats, diff, plot
from . import inspect as inspect_mod
from . import convert as convert_mod
from . import io as clip_io
from .errors import StepcliError, one_line
from .step import database


class Finite(click.FloatRange):
    """A finite number, optionally bounded: nan and inf are bad usage (exit 2)."""

    name = "float"

    def convert(self, value, param, ctx):
        number = super().convert(value, param, ctx)
        if not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return number


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="stepcli")
def cli():
    """Make a character step between two standing motion-capture clips."""


@cli.command("diff")
@click.argument("a", type=click.Path(dir_okay=False))
@click.argument("b", type=click.Path(dir_okay=False))
@click.option("--tol-pos", type=Finite(min=0.0), default=diff.DEFAULT_TOL_POS, show_default=True,
              help="Largest allowed world joint-position difference, file units.")
@click.option("--tol-rot", type=Finite(min=0.0), default=diff.DEFAULT_TOL_ROT, show_default=True,
              help="Largest allowed local joint-rotation difference, degrees.")
@click.option("--json", "as_json", is_flag=True, help="Print the full result as JSON (for CI).")
@click.pass_context
def diff_command(ctx, a, b, tol_pos, tol_rot, as_json):
    """Compare clips A and B of one skeleton: exit 0 if they match within tolerance, 1 if not, 2 if unreadable."""
    result = diff.compare_files(a, b, tol_pos, tol_rot)
    click.echo(diff.to_json(result) if as_json else diff.format_text(result), nl=False)
    ctx.exit(0 if result["ok"] else 1)


class FloorPoint(click.ParamType):
    """``X,Z``: a floor point (negative values work: ``--foot=-28.7,33`` or ``--foot -28.7,33``)."""

    name = "X,Z"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        try:
            x, z = (float(v) for v in str(value).split(","))
        except ValueError:
            self.fail(f"expected two numbers 'X,Z', got '{value}'", param, ctx)
        if not all(np.isfinite([x, z])):
            self.fail(f"'{value}' is not a finite point", param, ctx)
        return (x, z)


@cli.command("transition")
@click.argument("a", type=click.Path(dir_okay=False))
@click.argument("b", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Output clip (.bvh, .fbx, or - for BVH on stdout).")
@click.option("--report", "report_path", type=click.Path(dir_okay=False), help="Write the JSON report here.")
@click.option("--foot", type=FloorPoint(), help="Stepping ankle target X,Z on the floor, A's world and units.")
@click.option("--duration", type=Finite(), help="Transition length in seconds [default: 0.8].")
@click.option("--stepping-foot", type=click.Choice(["auto", "left", "right"]), default="auto", show_default=True)
@click.option("--from-frame", type=int, help="A's frame I where the transition starts [default: last].")
@click.option("--to-frame", type=int, help="B's frame J where it ends [default: first].")
@click.option("--method", type=click.Choice(["step", "blend"]), default="step", show_default=True,
              help="step: the paper's algorithm; blend: the naive global blend, for comparison.")
@click.option("--model", type=click.Choice(["fitted", "paper"]), default="fitted", show_default=True,
              help="Calibration: the paper's constants or ones fitted to captures.")
@click.option("--foot-width", type=Finite(), help="Override the foot-speed bell width w.")
@click.option("--joint-map", type=click.Path(dir_okay=False, exists=True), help="JSON part -> joint name map.")
@click.option("--up", type=click.Choice(["x", "y", "z"]), help="Up axis [default: detected].")
@click.option("--units", help="File unit: m, cm, mm, in or metres per unit [default: from leg length].")
@click.option("--timings", "include_timing", is_flag=True, help="Add wall-clock times to the report (not deterministic).")
@click.option("--concat", is_flag=True, help="Write A up to I, the transition, then B after J, as one clip.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False),
              help="Also draw the report as a PNG here (as stepcli plot; needs the plot extra).")
@click.option("--db", "db", type=click.Path(file_okay=False, exists=True),
              help="Step database folder [default: the bundled one].")
@click.option("--no-db", is_flag=True, help="Work from the two clips alone (the paper's second mode).")
@click.option("--facing", type=Finite(), help="Final body facing, degrees in A's world (0 = +X, 90 = +Z for Y-up); "
              "turns beyond one step become several steps.")
@click.option("--max-steps", type=click.IntRange(min=1), default=8, show_default=True,
              help="Most steps to plan for a target beyond one step's reach, or a --facing turn.")
def transition_command(a, b, output, report_path, foot, duration, stepping_foot, from_frame, to_frame,
                       method, model, foot_width, joint_map, up, units, include_timing, concat, plot_path,
                       db, no_db, facing, max_steps):
    """Step from clip A (at --from-frame) into clip B (at --to-frame) and write the transition."""
    rep = api.transition_files(
        a, b, output, report_path, plot_path=plot_path, joint_map=joint_map, up=up, units=units,
        from_frame=from_frame, to_frame=to_frame, target=foot, duration=duration,
        stepping_foot=stepping_foot, method=method, model=model, foot_width=foot_width,
        include_timing=include_timing, concat=concat,
        db=None if no_db else (db or api.default_database()), facing=facing, max_steps=max_steps,
    )
    for warning in rep["warnings"]:
        click.echo(f"stepcli: warning: {one_line(warning)}", err=True)
    if output != "-":
        click.echo(f"{output}: {api.one_line_summary(rep)}" + (f"; report {report_path}" if report_path else ""),
                   err=True)


@cli.command("inspect")
@click.argument("clip", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
@click.option("--joint-map", type=click.Path(dir_okay=False, exists=True), help="JSON part -> joint name map.")
@click.option("--up", type=click.Choice(["x", "y", "z"]), help="Up axis [default: detected].")
@click.option("--units", help="File unit: m, cm, mm, in or metres per unit [default: from leg length].")
def inspect_command(clip, as_json, joint_map, up, units):
    """Summarise CLIP: skeleton, legs and feet found, foot contacts and steps."""
    result = inspect_mod.inspect_file(clip, joint_map, up=up, units=units)
    click.echo(inspect_mod.to_json(result) if as_json else inspect_mod.format_text(result), nl=False)


@cli.command("convert")
@click.argument("src", metavar="IN", type=click.Path(dir_okay=False))
@click.argument("dst", metavar="OUT", type=click.Path(dir_okay=False))
@click.option("--frames", help="Keep frames I:J (Python slice; negative counts from the end).")
@click.option("--fps", type=Finite(), help="Resample to this many frames per second.")
@click.option("--rotation-order", help="Rewrite every rotating joint's channels in this order, e.g. ZXY.")
def convert_command(src, dst, frames, fps, rotation_order):
    """Copy clip IN to OUT, optionally cut, resampled and with new rotation orders."""
    api.check_writes({"IN": src}, {"OUT": dst})
    frame_range = None if frames is None else convert_mod.parse_frame_range(frames)
    api.check_outputs(dst)
    motion = clip_io.load(src)
    result = convert_mod.convert(motion, frames=frame_range, fps=fps, rotation_order=rotation_order)
    clip_io.save(result, dst)
    click.echo(f"{dst}: {result.num_frames} frames at {result.fps:.6g} fps", err=True)


@cli.command("batch")
@click.argument("jobs_file", metavar="JOBS", type=click.Path(dir_okay=False))
@click.option("-o", "--output-dir", "outdir", required=True, type=click.Path(file_okay=False),
              help="Folder the jobs' output and report paths are relative to (created if missing).")
@click.option("-j", "--jobs", "workers", type=click.IntRange(min=1), help="Worker processes [default: one per core].")
@click.option("--quiet", is_flag=True, help="No progress bar (it is drawn only on a terminal anyway).")
@click.pass_context
def batch_command(ctx, jobs_file, outdir, workers, quiet):
    """Run the transitions listed in JOBS (CSV with a header row, or a JSON list) in parallel.

    Fields: a, b, output (required); report, foot (X,Z), duration, stepping_foot,
    from_frame, to_frame, model, method, foot_width, concat, joint_map, up, units, db, no_db,
    facing, max_steps.
    Exit 0 if every job succeeded, 1 if any failed, 2 for an unusable jobs file.
    """
    result = batch.run(batch.read_jobs(jobs_file, outdir), workers=workers, quiet=quiet)
    click.echo(batch.format_summary(result), err=True)
    ctx.exit(1 if result.failed else 0)


@cli.command("plot")
@click.argument("report_path", metavar="REPORT.json", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="PNG to write (- for stdout).")
def plot_command(report_path, output):
    """Draw a transition report: top view of foot and COM paths, foot speed, COM speed (needs the plot extra)."""
    plot.plot_file(report_path, output)
    if output != "-":
        click.echo(f"{output}: figure of {report_path}", err=True)


@cli.group("db")
def db_group():
    """Step databases: build one from captures, list, show and summarise it."""


@db_group.command("build")
@click.argument("sources", metavar="SRC...", nargs=-1, required=True, type=click.Path())
@click.option("-o", "--output", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Database folder to write (replaced whole if it is one already).")
@click.option("--min-distance", type=Finite(min=0.0), default=database.DEFAULT_MIN_DISTANCE,
              show_default=True, help="Shortest step kept, leg lengths.")
@click.option("--mirror", is_flag=True, help="Add a left/right mirrored copy of every example.")
def db_build_command(sources, out_dir, min_distance, mirror):
    """Find every from-rest step in the BVH files or folders SRC and write a database."""
    db = database.build(sources, out_dir, min_distance=min_distance, mirror=mirror)
    stats = dbstats.statistics(db)
    click.echo(f"{out_dir}: {stats['examples']} examples ({stats['originals']} captured, "
               f"{stats['mirrored']} mirrored)", err=True)


@db_group.command("list")
@click.argument("path", metavar="DIR", type=click.Path())
def db_list_command(path):
    """List the examples of the database DIR."""
    click.echo(dbstats.format_list(database.load(path)), nl=False)


@db_group.command("show")
@click.argument("path", metavar="DIR", type=click.Path())
@click.argument("name")
def db_show_command(path, name):
    """Show one example of the database DIR in detail."""
    db = database.load(path)
    click.echo(dbstats.format_example(database.find(db, name)), nl=False)


@db_group.command("stats")
@click.argument("path", metavar="DIR", type=click.Path())
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), help="PNG with Figures 1 and 2 side by side.")
@click.option("--foot-plot", type=click.Path(dir_okay=False), help="PNG of Figure 1 (foot speed) alone.")
@click.option("--com-plot", type=click.Path(dir_okay=False), help="PNG of Figure 2 (COM speed) alone.")
def db_stats_command(path, plot_path, foot_plot, com_plot):
    """Counts per source and direction, step lengths, fitted foot-speed widths; the paper's figures."""
    db = database.load(path)
    click.echo(dbstats.format_statistics(db, dbstats.statistics(db)), nl=False)
    if plot_path or foot_plot or com_plot:
        for written in dbstats.save_figures(db, combined=plot_path, foot=foot_plot, com=com_plot):
            click.echo(f"wrote {written}", err=True)


@cli.command("fit")
@click.argument("sources", metavar="SRC...", nargs=-1, required=True, type=click.Path(dir_okay=False, exists=True))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="Parameter file to write (JSON).")
def fit_command(sources, output):
    """Fit the stepping model's parameters to the from-rest steps in clips SRC... and write them."""
    from . import fit
    result = fit.fit(sources)
    fit.write(result, output)
    click.echo(f"{output}: fitted on {result['measured']['steps']} steps from {len(result['measured']['sources'])} clips", err=True)


@cli.command("evaluate")
@click.argument("sources", metavar="SRC...", nargs=-1, required=True, type=click.Path(dir_okay=False, exists=True))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Markdown file whose generated tables (between the results markers) are replaced.")
def evaluate_command(sources, output):
    """Evaluate the transition on the captured steps in SRC... (same take and across takes) and write the tables."""
    from . import evaluate
    evaluate.write(evaluate.run(sources), output)
    click.echo(f"{output}: tables written", err=True)


@cli.command("steps")
@click.argument("a", type=click.Path(dir_okay=False))
@click.option("--footprints", required=True,
              help="Steps in order: 'L:X,Z;R:X,Z@DEG;...' (stepping ankle floor point, optional body facing in degrees).")
@click.option("--durations", help="Seconds per step, comma-separated, or one for all [default: 0.8].")
@click.option("--timings", "step_timings", help="Lift-off:landing seconds from each step's start, e.g. 0.2:0.5,0.1:0.4.")
@click.option("--from-frame", type=int, help="A's frame I where the first step starts [default: last].")
@click.option("--end", "end_path", type=click.Path(dir_okay=False), help="The last step goes into this clip's stance.")
@click.option("--end-frame", type=int, help="Frame of --end the last step ends on [default: first].")
@click.option("--model", type=click.Choice(["fitted", "paper"]), default="fitted", show_default=True)
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="Output clip (.bvh, .fbx).")
@click.option("--report", "report_path", type=click.Path(dir_okay=False), help="Write the JSON report here.")
@click.option("--joint-map", type=click.Path(dir_okay=False, exists=True), help="JSON part -> joint name map.")
@click.option("--up", type=click.Choice(["x", "y", "z"]), help="Up axis [default: detected].")
@click.option("--units", help="File unit: m, cm, mm, in or metres per unit [default: from leg length].")
def steps_command(a, footprints, durations, step_timings, from_frame, end_path, end_frame, model, output,
                  report_path, joint_map, up, units):
    """Take a series of steps from clip A onto the given footprints (the paper's careful stepping)."""
    from . import multistep

    rep = multistep.steps_files(a, output, report_path, footprints, durations=durations, timings=step_timings,
                                end_path=end_path, end_frame=end_frame, from_frame=from_frame, model=model,
                                joint_map=joint_map, up=up, units=units)
    s = rep["summary_mm"]
    click.echo(f"{output}: {rep['summary']['steps']} steps, {rep['summary']['frames']} frames; max support slide "
               f"{s['max_support_foot_slide']:.2f} mm, max final foot error {s['max_final_foot_error']:.2f} mm, "
               f"max seam COM velocity jump {rep['summary_m_per_s']['max_seam_com_velocity_jump']:.3f} m/s"
               + (f"; report {report_path}" if report_path else ""), err=True)


def main(argv=None) -> int:
    """Console entry point: run the command, turn errors into one line and an exit code.

    SIGTERM is handled as Ctrl-C (KeyboardInterrupt, exit 130), so a killed
    run unwinds and its atomic writes delete their temporary files.
    """
    previous = _terminate_as_interrupt()
    try:
        return _run(argv)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _terminate_as_interrupt():
    """Make SIGTERM raise KeyboardInterrupt (main thread only); the old handler, or None."""
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, _raise_interrupt)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt()


def _run(argv) -> int:
    try:
        # Outside standalone mode click returns (not raises) the code of ctx.exit(n).
        code = cli.main(args=argv, prog_name="stepcli", standalone_mode=False)
        return code if isinstance(code, int) else 0
    except click.exceptions.Exit as e:
        return e.exit_code
    except click.ClickException as e:
        click.echo(f"stepcli: error: {one_line(e.format_message())}", err=True)
        return e.exit_code
    except StepcliError as e:
        click.echo(f"stepcli: error: {e}", err=True)
        return e.exit_code
    except (KeyboardInterrupt, click.Abort):
        click.echo("stepcli: interrupted", err=True)
        return 130
    except BrokenPipeError:
        # The reader went away (`stepcli ... -o - | head`): exit quietly, non-zero, and
        # point stdout at /dev/null so Python's final flush does not complain either.
        _discard_stdout()
        return 1
    except OSError as e:  # I/O the commands do not name themselves (a folder vanished, a device failed)
        where = f"{e.filename}: " if e.filename else "I/O error: "  # none: most likely standard output
        click.echo(f"stepcli: error: {one_line(where)}{e.strerror or e}", err=True)
        return 1
    except Exception as e:  # an internal bug: say so in one line, keep the traceback opt-in
        if os.environ.get("STEPCLI_DEBUG"):
            raise
        click.echo(f"stepcli: internal error: {one_line(f'{type(e).__name__}: {e}')} "
                   "(STEPCLI_DEBUG=1 shows the traceback)", err=True)
        return 1


def _discard_stdout() -> None:
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # no real stdout (a test's capture): nothing to flush
        pass
