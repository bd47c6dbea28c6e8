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

from . import __version__, api, limits, report
from .errors import StepcliError, one_line
from .step import database

# Each command imports what it needs when it runs (a one-shot transition should not pay for
# plotting, batch pools or FBX); commands whose options are read from their module (diff's
# tolerances, the viewer's layouts, the sheet's frame counts) are built on first use by LazyGroup.


def quiet_option(command):
    """Every subcommand's ``--quiet``: nothing on stderr but errors."""
    return click.option("-q", "--quiet", is_flag=True,
                        help="Print nothing on stderr but errors (no progress, warnings or summary line).")(command)


def _say(quiet: bool, text: str) -> None:
    if not quiet:
        click.echo(text, err=True)


# Input files: a missing one is bad usage (exit 2) in every command, named by click.
CLIP = click.Path(dir_okay=False, exists=True)
FLOOR_HELP = ("the floor's two axes in A's world and units: X,Z on a Y-up clip, X,Y on a Z-up one "
              "(stepcli inspect says which)")


class Finite(click.FloatRange):
    """A finite number, optionally bounded: nan and inf are bad usage (exit 2)."""

    name = "float"

    def convert(self, value, param, ctx):
        number = super().convert(value, param, ctx)
        if not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        if isinstance(value, str) and not limits.PLAIN_NUMBER.fullmatch(value):
            self.fail(f"{value!r} is not a plain decimal number (ASCII digits)", param, ctx)
        return number

    def _describe_range(self) -> str:
        # click describes an unbounded range as "x<=None" in --help: say nothing instead.
        return "" if self.min is None and self.max is None else super()._describe_range()


class LazyGroup(click.Group):
    """A click group whose commands listed in ``lazy`` ({name: function returning
    the command}) are built on first use, for commands whose options need their
    module: it is imported only when the command runs or is listed by ``--help``."""

    def __init__(self, *args, lazy=None, **kwargs):
        super().__init__(*args, **kwargs)
        self.lazy = dict(lazy or {})

    def list_commands(self, ctx):
        return sorted(set(super().list_commands(ctx)) | set(self.lazy))

    def get_command(self, ctx, name):
        if name in self.lazy and name not in self.commands:
            self.add_command(self.lazy[name](), name)
        return super().get_command(ctx, name)


def _diff_command():
    from . import diff

    @click.command("diff")
    @click.argument("a", type=CLIP)
    @click.argument("b", type=CLIP)
    @click.option("--tol-pos", type=Finite(min=0.0), default=diff.DEFAULT_TOL_POS, show_default=True,
                  help="Largest allowed world joint-position difference, file units.")
    @click.option("--tol-rot", type=Finite(min=0.0), default=diff.DEFAULT_TOL_ROT, show_default=True,
                  help="Largest allowed local joint-rotation difference, degrees.")
    @click.option("--json", "as_json", is_flag=True, help="Print the full result as JSON (for CI).")
    @click.option("-q", "--quiet", is_flag=True, help="Print nothing: the exit code alone says whether the clips match.")
    @click.pass_context
    def diff_command(ctx, a, b, tol_pos, tol_rot, as_json, quiet):
        """Compare clips A and B of one skeleton: exit 0 if they match within tolerance, 1 if not, 2 if unreadable."""
        result = diff.compare_files(a, b, tol_pos, tol_rot)
        if not quiet:
            click.echo(diff.to_json(result) if as_json else diff.format_text(result), nl=False)
        ctx.exit(0 if result["ok"] else 1)

    return diff_command


@click.group(cls=LazyGroup, lazy={"diff": lambda: _diff_command(), "view": lambda: _view_command(),
                                 "sheet": lambda: _sheet_command()},
             context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="stepcli")
def cli():
    """Make a character step between two standing motion-capture clips."""


class DatabasePath(click.Path):
    """A step database folder, or ``bundled`` for the package's own."""

    def __init__(self):
        super().__init__(file_okay=False, exists=True)

    def convert(self, value, param, ctx):
        if value == api.BUNDLED:
            path = api.default_database()
            if path is None:
                self.fail("this stepcli has no bundled step database", param, ctx)
            return path
        return super().convert(value, param, ctx)


class FloorPoint(click.ParamType):
    """Two numbers ``A,B``: a floor point or a step (negative values work:
    ``--foot=-28.7,33`` or ``--foot -28.7,33``)."""

    def __init__(self, name="X,Z", meaning=FLOOR_HELP):
        self.name, self.meaning = name, meaning

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        try:
            x, z = (limits.plain_float(v) for v in str(value).split(","))
        except ValueError:
            self.fail(f"expected two numbers {self.name} ({self.meaning}), got '{value}'", param, ctx)
        if not all(np.isfinite([x, z])):
            self.fail(f"'{value}' is not a finite point", param, ctx)
        return (x, z)


@cli.command("transition")
@click.argument("a", type=CLIP)
@click.argument("b", type=CLIP)
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Output clip (.bvh, .fbx, or - for BVH on stdout).")
@click.option("--report", "report_path", type=click.Path(dir_okay=False), help="Write the JSON report here.")
@click.option("--foot", type=FloorPoint(), help=f"Where the stepping ankle lands: a point in {FLOOR_HELP}.")
@click.option("--step", type=FloorPoint("FORWARD,LEFT", "metres"),
              help="Where the stepping ankle lands, in metres from the support ankle along the support foot "
                   "(FORWARD heel to toe, LEFT to its left): 0.3,-0.2 puts the right foot 30 cm ahead of the "
                   "left and 20 cm to its right. With --stepping-foot auto the sign of LEFT picks the foot.")
@click.option("--duration", type=Finite(),
              help="Transition length in seconds [default: 0.8; with --db, the chosen step example's].")
@click.option("--stepping-foot", type=click.Choice(["auto", "left", "right"]), default="auto", show_default=True,
              help="The foot that steps; auto: the one whose placement of B lands nearest the target (else the "
                   "one A's weight is leaving; with --step, the sign of LEFT), explained in the report.")
@click.option("--from-frame", type=int, help="A's frame I where the transition starts [default: last].")
@click.option("--to-frame", type=int, help="B's frame J where it ends [default: first].")
@click.option("--method", type=click.Choice(["step", "blend"]), default="step", show_default=True,
              help="step: the paper's algorithm; blend: the naive global blend, for comparison.")
@click.option("--model", type=click.Choice(["fitted", "paper"]), default="fitted", show_default=True,
              help="Calibration: the paper's constants or ones fitted to captures.")
@click.option("--foot-width", type=Finite(), help="Override the foot-speed bell width w.")
@click.option("--joint-map", type=click.Path(dir_okay=False, exists=True),
              help="JSON part -> joint name map (docs/joint-map.md; stepcli inspect --joint-map-template writes one).")
@click.option("--up", type=click.Choice(["x", "y", "z"]), help="Up axis [default: detected].")
@click.option("--units", help="File unit: m, dm, cm, mm, in or metres per unit [default: from the leg length].")
@click.option("--timings", "step_timings", metavar="T1:T2",
              help="Lift-off and landing, seconds from the transition's start [default: read from the clips].")
@click.option("--wall-clock", "include_timing", is_flag=True,
              help="Add wall-clock times to the report (not deterministic).")
@click.option("--concat", is_flag=True,
              help="Write A up to I, the transition, then B after J, as one clip: B carried on from the transition, "
                   "a foot on a moved target held there while B keeps it down (docs/concat.md).")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False),
              help="Also draw the report as a PNG here (as stepcli plot; needs the plot extra).")
@click.option("--view", "view_path", type=click.Path(dir_okay=False),
              help="Also write a viewer page (HTML) here: the transition beside the naive blend.")
@click.option("--db", "db", type=DatabasePath(),
              help="Take the nearest example from this step database folder ('bundled': the one in the package). "
                   "[default: none: measured on held-out captures, examples made most measures worse "
                   "(docs/results.md)]")
@click.option("--no-db", is_flag=True, help="Work from the two clips alone (the default; the paper's second mode).")
@click.option("--facing", type=Finite(), help="Final body facing, degrees in A's world (0 = +X, 90 = +Z for Y-up); "
              "turns beyond one step become several steps.")
@click.option("--max-steps", type=click.IntRange(min=1), default=8, show_default=True,
              help="Most steps to plan for a target beyond one step's reach, or a --facing turn.")
@quiet_option
def transition_command(a, b, output, report_path, foot, step, duration, stepping_foot, from_frame, to_frame,
                       method, model, foot_width, joint_map, up, units, step_timings, include_timing, concat,
                       plot_path, view_path, db, no_db, facing, max_steps, quiet):
    """Step from clip A (at --from-frame) into clip B (at --to-frame) and write the transition."""
    from .step import plan

    timings = None if step_timings is None else plan.parse_timings(step_timings, 1)[0]
    rep = api.transition_files(
        a, b, output, report_path, plot_path=plot_path, joint_map=joint_map, up=up, units=units,
        from_frame=from_frame, to_frame=to_frame, target=foot, step=step, duration=duration, timings=timings,
        stepping_foot=stepping_foot, method=method, model=model, foot_width=foot_width,
        include_timing=include_timing, concat=concat, view=view_path,
        db=None if no_db else db, facing=facing, max_steps=max_steps,
    )
    for warning in rep["warnings"]:
        _say(quiet, f"stepcli: warning: {one_line(warning)}")
    if output != "-":
        _say(quiet, f"{output}: {api.one_line_summary(rep)}" + (f"; report {report_path}" if report_path else "")
             + (f"; page {view_path}" if view_path else ""))


@cli.command("inspect")
@click.argument("clip", type=CLIP)
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
@click.option("--joint-map-template", "template", is_flag=True,
              help="Print a joint map (JSON, docs/joint-map.md) filled with the parts found, null where none was, "
                   "to edit and give back with --joint-map.")
@click.option("--joint-map", type=click.Path(dir_okay=False, exists=True),
              help="JSON part -> joint name map (docs/joint-map.md).")
@click.option("--up", type=click.Choice(["x", "y", "z"]), help="Up axis [default: detected].")
@click.option("--units", help="File unit: m, dm, cm, mm, in or metres per unit [default: from the leg length].")
@click.option("--frame", "frames", metavar="N|N,M,...|I:J",
              help="Give the feet at these frames (from 0; a range I:J excludes J, negative counts from the end) "
                   "[default: the first and the last].")
@quiet_option
def inspect_command(clip, as_json, template, joint_map, up, units, frames, quiet):
    """Describe CLIP, any BVH or FBX: skeleton and hierarchy, the legs, feet and arms found (or what could
    not be), where the ankles and toes are at the first and last frame (or --frame's), foot contacts and steps."""
    from . import inspect as inspect_mod

    if template:
        click.echo(inspect_mod.joint_map_template(clip, joint_map, up=up, units=units), nl=False)
        return
    result = inspect_mod.inspect_file(clip, joint_map, up=up, units=units, frames=frames)
    click.echo(inspect_mod.to_json(result) if as_json else inspect_mod.format_text(result), nl=False)


@cli.command("convert")
@click.argument("src", metavar="IN", type=CLIP)
@click.argument("dst", metavar="OUT", type=click.Path(dir_okay=False))
@click.option("--frames", help="Keep frames I:J (Python slice; negative counts from the end).")
@click.option("--fps", type=Finite(), help="Resample to this many frames per second.")
@click.option("--rotation-order", help="Rewrite every rotating joint's channels in this order, e.g. ZXY.")
@quiet_option
def convert_command(src, dst, frames, fps, rotation_order, quiet):
    """Copy clip IN to OUT, optionally cut, resampled and with new rotation orders."""
    from . import convert as convert_mod
    from . import io as clip_io

    api.check_writes({"IN": src}, {"OUT": dst})
    api.check_outputs(dst)
    try:
        frame_range = None if frames is None else convert_mod.parse_frame_range(frames)
        motion = clip_io.load(src)
        result = convert_mod.convert(motion, frames=frame_range, fps=fps, rotation_order=rotation_order)
    except StepcliError as e:
        raise e.naming(src) from None
    clip_io.save(result, dst)
    _say(quiet, f"{dst}: {result.num_frames} frames at {result.fps:.6g} fps")


@cli.command("batch")
@click.argument("jobs_file", metavar="JOBS", type=CLIP)
@click.option("-o", "--output-dir", "outdir", required=True, type=click.Path(file_okay=False),
              help="Folder the jobs' output and report paths are relative to (created if missing).")
@click.option("-j", "--jobs", "workers", type=click.IntRange(min=1), help="Worker processes [default: one per core].")
@click.option("-q", "--quiet", is_flag=True,
              help="No progress bar (it is drawn only on a terminal anyway) and no summary; errors still show.")
@click.option("--scheduler", envvar="STEPCLI_SCHEDULER", metavar="tcp://HOST:PORT",
              help="Run the jobs on the Dask cluster of this scheduler (the cluster extra; paths on a filesystem "
                   "the workers share) [default: $STEPCLI_SCHEDULER, else local processes].")
@click.option("--resume", is_flag=True,
              help="Skip the jobs OUTDIR/manifest.jsonl lists as done whose inputs, options and outputs "
                   "are unchanged and whose outputs exist.")
@click.pass_context
def batch_command(ctx, jobs_file, outdir, workers, quiet, scheduler, resume):
    """Run the transitions listed in JOBS (CSV with a header row, or a JSON list) in parallel.

    Fields: a, b, output (required); report, foot (X,Z), step (FORWARD,LEFT), duration, stepping_foot,
    from_frame, to_frame, model, method, foot_width, concat, joint_map, up, units, db, no_db,
    facing, max_steps. Each job's line goes to OUTDIR/manifest.jsonl as it ends.
    Exit 0 if every job succeeded, 1 if any failed, 2 for an unusable jobs file.
    """
    from . import batch, manifest

    if scheduler and workers is not None:
        raise click.UsageError("-j is the number of local processes: a Dask cluster has its own workers")
    result = batch.run(batch.read_jobs(jobs_file, outdir), workers=workers, quiet=quiet,
                       manifest_path=manifest.path_in(outdir), resume=resume, scheduler=scheduler or None)
    _say(quiet and not result.failed, batch.format_summary(result))
    ctx.exit(1 if result.failed else 0)


@cli.command("plot")
@click.argument("report_path", metavar="REPORT.json", type=CLIP)
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="PNG to write (- for stdout).")
@quiet_option
def plot_command(report_path, output, quiet):
    """Draw a transition or steps report: top view of foot and COM paths, foot speed, COM speed
    (needs the plot extra)."""
    from . import plot

    api.check_writes({"REPORT.json": report_path}, {"-o": output})
    plot.plot_file(report_path, output)
    if output != "-":
        _say(quiet, f"{output}: figure of {report_path}")


@cli.group("db")
def db_group():
    """Step databases: build one from captures, list, show and summarise it."""


@db_group.command("build")
@click.argument("sources", metavar="SRC...", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("-o", "--output", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Database folder to write (replaced whole if it is one already).")
@click.option("--min-distance", type=Finite(min=0.0), default=database.DEFAULT_MIN_DISTANCE,
              show_default=True, help="Shortest step kept, leg lengths.")
@click.option("--mirror", is_flag=True, help="Add a left/right mirrored copy of every example.")
@click.option("--joint-map", type=click.Path(dir_okay=False, exists=True),
              help="JSON part -> joint name map for every source (docs/joint-map.md); kept in the database.")
@quiet_option
def db_build_command(sources, out_dir, min_distance, mirror, joint_map, quiet):
    """Find every from-rest step in the BVH files or folders SRC and write a database.

    A file that cannot be read or mapped is left out with one warning line, and counted in the summary."""
    from tqdm import tqdm

    from .db import listing, store

    skipped = []

    def skip(path, message):
        skipped.append(path)
        if not quiet:
            tqdm.write(f"stepcli: warning: skipped {message if str(path) in message else f'{path}: {message}'}",
                       file=sys.stderr)

    files = store.source_files(sources, skip_dir=out_dir)
    db = api.build_database(sources, out_dir, min_distance=min_distance, mirror=mirror, joint_map=joint_map,
                            skip=skip, progress=False if quiet else None)
    if skipped and len(skipped) == len(files):
        raise StepcliError(f"{out_dir}: none of the {len(files)} source files could be read or mapped "
                           f"(the database written has no examples)")
    stats = listing.statistics(db)
    _say(quiet, f"{out_dir}: {stats['examples']} examples ({stats['originals']} captured, {stats['mirrored']} "
                f"mirrored) from {len(files) - len(skipped)} files"
                + (f"; {len(skipped)} skipped (cannot be read or mapped)" if skipped else ""))


@db_group.command("list")
@click.argument("path", metavar="[DIR]", required=False, type=click.Path(exists=True, file_okay=False))
@quiet_option
def db_list_command(path, quiet):
    """List the examples of the database DIR [default: the bundled one]."""
    from .db import listing

    click.echo(listing.format_list(_database(path)), nl=False)


def _database(path):
    """The database at ``path``, or the bundled one when ``path`` is None."""
    if path is None:
        path = api.default_database()
        if path is None:
            raise StepcliError("this stepcli has no bundled step database (give DIR)")
    return api.load_database(path)


@db_group.command("show")
@click.argument("path", metavar="DIR", type=click.Path(exists=True, file_okay=False))
@click.argument("name")
@quiet_option
def db_show_command(path, name, quiet):
    """Show one example of the database DIR in detail."""
    from .db import listing

    db = api.load_database(path)
    click.echo(listing.format_example(database.find(db, name)), nl=False)


@db_group.command("stats")
@click.argument("path", metavar="[DIR]", required=False, type=click.Path(exists=True, file_okay=False))
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), help="PNG with Figures 1 and 2 side by side.")
@click.option("--foot-plot", type=click.Path(dir_okay=False), help="PNG of Figure 1 (foot speed) alone.")
@click.option("--com-plot", type=click.Path(dir_okay=False), help="PNG of Figure 2 (COM speed) alone.")
@quiet_option
def db_stats_command(path, plot_path, foot_plot, com_plot, quiet):
    """Counts per source and direction, step lengths, fitted foot-speed widths; the paper's figures
    (DIR defaults to the bundled database)."""
    from .db import listing

    api.check_writes({}, {"--plot": plot_path, "--foot-plot": foot_plot, "--com-plot": com_plot})
    db = _database(path)
    click.echo(listing.format_statistics(db, listing.statistics(db)), nl=False)
    if plot_path or foot_plot or com_plot:
        from .research import figures

        for written in figures.save_figures(db, combined=plot_path, foot=foot_plot, com=com_plot):
            _say(quiet, f"wrote {written}")


@cli.command("fit")
@click.argument("sources", metavar="SRC...", nargs=-1, required=True, type=click.Path(dir_okay=False, exists=True))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="Parameter file to write (JSON).")
@quiet_option
def fit_command(sources, output, quiet):
    """Fit the stepping model's parameters to the from-rest steps in clips SRC... and write them."""
    from .research import fit

    api.check_writes({f"SRC {k + 1}": src for k, src in enumerate(sources)}, {"-o": output})
    result = api.fit(sources)
    fit.write(result, output)
    _say(quiet, f"{output}: fitted on {result['measured']['steps']} steps from {len(result['measured']['sources'])} clips")


@cli.command("evaluate")
@click.argument("sources", metavar="SRC...", nargs=-1, required=True, type=click.Path(dir_okay=False, exists=True))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Markdown file whose generated region (between the results markers) is replaced.")
@click.option("--work", default=os.path.join("out", "evaluate"), show_default=True, type=click.Path(file_okay=False),
              help="Folder for the step database built from SRC (derived from them: keep it out of the package).")
@click.option("--database-doc", type=click.Path(dir_okay=False),
              help="Also the Markdown file whose database region (with and without each database) is replaced.")
@click.option("--multistep-doc", type=click.Path(dir_okay=False),
              help="Also the Markdown file whose multistep region (captured sequences of steps) is replaced.")
@click.option("--check", is_flag=True,
              help="Write nothing: exit 1, listing the lines that differ, if OUTPUT's generated region is not what "
                   "this evaluation gives (for CI).")
@quiet_option
def evaluate_command(sources, output, work, database_doc, multistep_doc, check, quiet):
    """Score the transition on the captured steps in SRC..., each subject or source held out in turn
    (docs/results.md), against the naive blend and the industry method; write or check the tables."""
    from .research import evaluate

    documents = [(path, name) for path, name in ((output, "results"), (database_doc, "database"),
                                                  (multistep_doc, "multistep")) if path]
    if not check:
        api.check_writes({}, {"-o": output, "--database-doc": database_doc, "--multistep-doc": multistep_doc})
    result = api.evaluate(sources, work, say=None if quiet else lambda text: click.echo(text, err=True))
    for path, name in documents:
        if not check:
            evaluate.write(result, path, name)
            _say(quiet, f"{path}: tables written")
            continue
        with open(path, encoding="utf-8") as f:
            stale = evaluate.stale_lines(f.read(), result, name)
        if stale:
            click.echo("\n".join(stale), err=True)
            raise StepcliError(f"{path}: its generated tables are not what this evaluation gives "
                               f"({len(stale)} lines differ): run make results")
        _say(quiet, f"{path}: up to date")


@cli.command("steps")
@click.argument("a", type=CLIP)
@click.option("--footprints", required=True,
              help="Steps in order: 'L:X,Z;R:X,Z@DEG;...' (stepping ankle floor point, optional body facing in degrees).")
@click.option("--durations", help="Seconds per step, comma-separated, or one for all [default: as a person's steps "
              "flowing one into the next (the fitted gait); with --model paper 0.8 each].")
@click.option("--timings", "step_timings", help="Lift-off:landing seconds from each step's start, e.g. 0.2:0.5,0.1:0.4.")
@click.option("--from-frame", type=int, help="A's frame I where the first step starts [default: last].")
@click.option("--end", "end_path", type=CLIP, help="The last step goes into this clip's stance.")
@click.option("--end-frame", type=int, help="Frame of --end the last step ends on [default: first].")
@click.option("--model", type=click.Choice(["fitted", "paper"]), default="fitted", show_default=True,
              help="Calibration: the paper's constants or ones fitted to captures.")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="Output clip (.bvh, .fbx).")
@click.option("--report", "report_path", type=click.Path(dir_okay=False), help="Write the JSON report here.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False),
              help="Also draw the report as a PNG here (as stepcli plot; needs the plot extra).")
@click.option("--joint-map", type=click.Path(dir_okay=False, exists=True),
              help="JSON part -> joint name map (docs/joint-map.md).")
@click.option("--up", type=click.Choice(["x", "y", "z"]), help="Up axis [default: detected].")
@click.option("--units", help="File unit: m, dm, cm, mm, in or metres per unit [default: from the leg length].")
@click.option("--view", "view_path", type=click.Path(dir_okay=False),
              help="Also write a viewer page (HTML) here: the steps beside the naive blend.")
@quiet_option
def steps_command(a, footprints, durations, step_timings, from_frame, end_path, end_frame, model, output,
                  report_path, plot_path, joint_map, up, units, view_path, quiet):
    """Take a series of steps from clip A onto the given footprints (the paper's careful stepping)."""
    rep = api.steps_files(a, output, report_path, footprints, durations=durations, timings=step_timings,
                          end_path=end_path, end_frame=end_frame, from_frame=from_frame, model=model,
                          joint_map=joint_map, up=up, units=units, plot_path=plot_path, view=view_path)
    for warning in rep["warnings"]:
        _say(quiet, f"stepcli: warning: {one_line(warning)}")
    s = rep["summary_mm"]
    notes = [label + n.short for label, n in report.labelled_notes(rep, duration_given=True)]
    _say(quiet, f"{output}: {rep['summary']['steps']} steps, {rep['summary']['frames']} frames; max support slide "
                f"{s['max_support_foot_slide']:.2f} mm, max final foot error {s['max_final_foot_error']:.2f} mm, "
                f"max seam COM velocity jump {rep['summary_m_per_s']['max_seam_com_velocity_jump']:.3f} m/s"
                + "".join(f"; {n}" for n in notes) + (f"; report {report_path}" if report_path else "")
                + (f"; page {view_path}" if view_path else ""))


def _picture_options(command):
    """The options `view` and `sheet` share: clips, reports, body overrides."""
    options = [
        click.argument("clips", metavar="CLIP...", nargs=-1, required=True, type=click.Path(dir_okay=False)),
        click.option("--report", "reports", multiple=True, type=click.Path(dir_okay=False),
                     help="A transition or steps report (JSON) of a clip; the k-th --report goes with the k-th clip."),
        click.option("--title", help="Title [default: the clips' names]."),
        click.option("--joint-map", type=click.Path(dir_okay=False, exists=True), help="JSON part -> joint name map."),
        click.option("--up", type=click.Choice(["x", "y", "z"]), help="Up axis [default: the report's, else detected]."),
        click.option("--units", help="File unit: m, dm, cm, mm, in or metres per unit [default: the report's, "
                     "else from the leg length]."),
    ]
    for option in reversed(options):
        command = option(command)
    return command


def _view_command():
    from . import view

    @click.command("view")
    @_picture_options
    @click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="HTML page to write.")
    @click.option("--layout", type=click.Choice(view.LAYOUTS),
                  help="overlay: the clips in one world; side: side by side [default: overlay when they start "
                       "within 2 m of each other].")
    @click.option("--paused", is_flag=True, help="Open at frame 0, paused, instead of playing.")
    @click.option("--frames", "frame_range", metavar="I:J",
                  help="Show frames I:J of every clip (Python slice; ':' for all) [default: all; a --concat "
                       "report's transition with 1 s either side].")
    @quiet_option
    def view_command(clips, reports, title, joint_map, up, units, output, layout, paused, frame_range, quiet):
        """Write one self-contained HTML page that plays CLIP... in 3-D on one timeline (docs/viewing.md)."""
        from .convert import parse_frame_range

        result = api.view_files(clips, output, reports, joint_map=joint_map, up=up, units=units, layout=layout,
                                title=title, autoplay=not paused,
                                frames=None if frame_range is None else parse_frame_range(frame_range))
        for line in result["decimated"]:
            _say(quiet, f"stepcli: warning: {one_line(line)}")
        if output != "-":
            _say(quiet, f"{output}: {result['clips']} clip{'s' if result['clips'] > 1 else ''}, {result['frames']} "
                        f"frames, {result['bytes'] / 1024:.0f} KB; open it in a web browser")

    return view_command


def _sheet_command():
    from . import sheet

    @click.command("sheet")
    @_picture_options
    @click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="PNG to write (- for stdout).")
    @click.option("--frames", type=click.IntRange(1, sheet.MAX_FRAMES), default=sheet.DEFAULT_FRAMES, show_default=True,
                  help="Evenly spaced frames per clip.")
    @click.option("--view", "view", type=click.Choice(sheet.VIEWS), default="body", show_default=True,
                  help=f"body: side and top views of the whole body; legs: the side view of the floor up to "
                       f"{sheet.LEGS_M:g} m, magnified (the feet lifting, pitching and landing).")
    @quiet_option
    def sheet_command(clips, reports, title, joint_map, up, units, output, frames, view, quiet):
        """Draw a contact sheet of CLIP...: side and top views of evenly spaced frames, a row per clip (plot extra)."""
        result = api.sheet_files(clips, output, reports, frames=frames, joint_map=joint_map, up=up, units=units,
                                 title=title, view=view)
        if output != "-":
            _say(quiet, f"{output}: {result['clips']} clip{'s' if result['clips'] > 1 else ''} x {result['frames']} "
                        "frames")

    return sheet_command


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
    except OSError as e:  # a folder that vanished, a full disk: the file and the problem, not a traceback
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
