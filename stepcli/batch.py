"""Many transitions in parallel: a jobs file in, clips and reports out, a manifest, a summary.

A job is one ``stepcli transition`` run. The jobs file is a CSV file with a
header row or a JSON list of objects; the fields are those of :data:`FIELDS`.
Input paths (``a``, ``b``, ``joint_map``, ``db``) are relative to the jobs file,
``output`` and ``report`` relative to the output folder. Each job's clip and
report are byte-identical to what ``stepcli transition`` writes given the
same (resolved) paths and options, since both go through :mod:`stepcli.api`.

Each worker process reads a clip once and keeps it (keyed by real path), so
a batch over a few long captures reads each of them once per worker, not
once per job; step databases are likewise kept per process by
:func:`stepcli.api.load_database`. A failing job is reported and the others go on. On SIGINT or
SIGTERM the pending jobs are cancelled and the running ones stop; files are
written atomically, and any temporary file a stopped job left is removed, so
only complete outputs remain.

The jobs run in local worker processes (:class:`LocalPool`) or, given a
scheduler's address, on a Dask cluster (:mod:`stepcli.cluster`); either way
each job's line goes to the batch's manifest as it ends, and ``--resume``
skips the jobs it lists as done (:mod:`stepcli.manifest`).
"""

import contextlib
import csv
import ctypes
import io as text_io
import json
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, fields

from tqdm import tqdm

from . import api, io, limits, manifest
from .body.skeleton import UNITS, parse_units
from .errors import QUOTE_LIMIT, StepcliError, UsageError, quoted, shorten
from .io import atomic, inputs

REQUIRED = ("a", "b", "output")


def _shown(value) -> str:
    """A jobs-file value for a message: text quoted (escaped, capped), anything else as JSON (capped)."""
    return quoted(value) if isinstance(value, str) else shorten(json.dumps(value), QUOTE_LIMIT)


def _text(value, name):
    if not isinstance(value, str):
        raise ValueError(f"{name} must be text, not {_shown(value)}")
    if "\0" in value:
        raise ValueError(f"{name} contains a NUL byte: {_shown(value)}")
    return value


def _integer(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, str)):
        raise ValueError(f"{name} must be a whole number, not {_shown(value)}")
    try:
        return int(value)
    except ValueError:
        raise ValueError(f"{name} must be a whole number, not {_shown(value)}") from None


def _count(value, name):
    number = _integer(value, name)
    if number < 1:
        raise ValueError(f"{name} must be at least 1, not {number}")
    return number


def _number(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ValueError(f"{name} must be a number, not {_shown(value)}")
    try:
        number = limits.plain_float(value) if isinstance(value, str) else float(value)
    except (ValueError, OverflowError):  # OverflowError: a JSON integer of hundreds of digits
        raise ValueError(f"{name} must be a number, not {_shown(value)}") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, not {_shown(value)}")
    return number


def _units(value, name):
    try:
        parse_units(_text(value, name))
    except StepcliError:
        raise ValueError(f"{name} must be one of {', '.join(UNITS)} or metres per unit "
                         f"(a positive number), not {_shown(value)}") from None
    return value


def _floor_point(value, name):
    """``"x,z"`` (as ``--foot``; ``"forward,left"`` as ``--step``) or a JSON pair [x, z]."""
    parts = value.split(",") if isinstance(value, str) else value
    if not isinstance(parts, list | tuple) or len(parts) != 2:
        form = "FORWARD,LEFT" if name == "step" else "X,Z"
        raise ValueError(f"{name} must be two numbers '{form}', not {_shown(value)}")
    return tuple(_number(p, name) for p in parts)


def _timings(value, name):
    """``"t1:t2"`` (as ``--timings``) or a JSON pair [t1, t2]: lift-off and landing, seconds."""
    parts = value.split(":") if isinstance(value, str) else value
    if not isinstance(parts, list | tuple) or len(parts) != 2:
        raise ValueError(f"{name} must be two numbers 'T1:T2', not {_shown(value)}")
    return tuple(_number(p, name) for p in parts)


def _flag(value, name):
    words = {"true": True, "yes": True, "1": True, "false": False, "no": False, "0": False}
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and value.lower() in words:
        return words[value.lower()]
    raise ValueError(f"{name} must be true or false, not {_shown(value)}")


def _choice(*allowed):
    def parse(value, name):
        if value not in allowed:
            raise ValueError(f"{name} must be one of {', '.join(allowed)}, not {_shown(value)}")
        return value
    return parse


# Jobs-file field -> (parser, api keyword). The transition options come in the
# order `stepcli transition` passes them to the api, which the report's
# "inputs" keeps, so batch reports match one-by-one reports byte for byte.
FIELDS = {
    "a": (_text, None), "b": (_text, None), "output": (_text, None), "report": (_text, None),
    "joint_map": (_text, None), "up": (_choice("x", "y", "z"), None), "units": (_units, None),
    "from_frame": (_integer, "from_frame"), "to_frame": (_integer, "to_frame"),
    "foot": (_floor_point, "target"), "step": (_floor_point, "step"), "duration": (_number, "duration"),
    "timings": (_timings, "timings"),
    "stepping_foot": (_choice("auto", "left", "right"), "stepping_foot"),
    "method": (_choice("step", "blend"), "method"), "model": (_choice("fitted", "paper"), "model"),
    "foot_width": (_number, "foot_width"), "concat": (_flag, "concat"),
    "db": (_text, "db"), "no_db": (_flag, None),
    "facing": (_number, "facing"), "max_steps": (_count, "max_steps"),
}
# The api.transition keywords `stepcli transition` passes, in its order, with
# the api's defaults (which are the command line's).
OPTION_ORDER = ("from_frame", "to_frame", "target", "step", "duration", "timings", "stepping_foot", "method", "model",
                "foot_width", "concat", "db", "facing", "max_steps")
OPTION_DEFAULTS = {f.name: f.default for f in fields(api.TransitionOptions) if f.name in OPTION_ORDER}
OPTION_DEFAULTS = {name: OPTION_DEFAULTS[name] for name in OPTION_ORDER}


@dataclass(frozen=True)
class Job:
    """One transition. Paths resolved (inputs against the jobs file's folder,
    outputs against the output folder) and normalised, as the reports and the
    manifest record them; ``options`` are api.transition keywords as (name,
    value) pairs in the command line's order. ``folder``: the folder relative
    paths are relative to, for a process elsewhere (a Dask worker); None: this
    process's working folder."""

    number: int
    label: str
    a: str
    b: str
    output: str
    report: str | None
    joint_map: str | None
    up: str | None
    units: str | None
    options: tuple
    folder: str | None = None

    def at(self, path):
        """Where this process finds ``path`` (None stays None)."""
        return path if path is None or self.folder is None else os.path.join(self.folder, path)


@dataclass
class Outcome:
    """What a worker sends back: an error line, or the headline errors in metres; the job's seconds."""

    number: int
    error: str | None = None
    final_foot_error_m: float | None = None
    max_com_error_m: float | None = None
    seconds: float | None = None


# ---------------------------------------------------------------- jobs file

def read_jobs(path, outdir) -> list:
    """The jobs of a CSV or JSON jobs file; UsageError (exit 2) naming the row on any problem."""
    try:
        text = inputs.read_text(path, "jobs file")
    except inputs.InputError as e:
        raise UsageError(str(e)) from None
    if "\0" in text:
        raise UsageError(f"{path} line {text[:text.index(chr(0))].count(chr(10)) + 1}: a NUL byte "
                         "(a jobs file is CSV or JSON text)")
    is_json = text.lstrip().startswith(("[", "{"))
    rows = _json_rows(path, text) if is_json else _csv_rows(path, text)
    if not rows:
        raise UsageError(f"{path}: no jobs")
    if os.path.exists(outdir) and not os.path.isdir(outdir):
        raise UsageError(f"{outdir}: not a folder (the batch's output folder, -o)")
    base = os.path.dirname(str(path))
    jobs = [_job(number, label, row, base, str(outdir)) for number, (label, row) in enumerate(rows, 1)]
    _check_outputs(jobs, path, outdir)
    return jobs


def _json_rows(path, text) -> list:
    try:
        data = inputs.json_value(text)
    except ValueError as e:
        raise UsageError(f"{path}: not valid JSON: {e}") from None
    if not isinstance(data, list):
        raise UsageError(f"{path}: a JSON jobs file is a list of objects")
    rows = []
    for i, row in enumerate(data, 1):
        label = f"{path} job {i}"
        if not isinstance(row, dict):
            raise UsageError(f"{label}: a job is an object with fields a, b, output, not {_shown(row)}")
        rows.append((label, {k: v for k, v in row.items() if v is not None}))
    return rows


def _csv_rows(path, text) -> list:
    reader = csv.reader(text_io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader, [])]
        unknown = [h for h in header if h not in FIELDS]
        if unknown:
            raise UsageError(f"{path} line 1: unknown column(s) {', '.join(map(quoted, unknown))} "
                             f"(columns: {', '.join(FIELDS)})")
        twice = sorted({h for h in header if header.count(h) > 1})
        if twice:
            raise UsageError(f"{path} line 1: duplicate column(s) {', '.join(twice)}")
        missing = [h for h in REQUIRED if h not in header]
        if missing:
            raise UsageError(f"{path} line 1: missing column(s) {', '.join(missing)}")
        rows = []
        for cells in reader:
            label = f"{path} line {reader.line_num}"
            if not any(c.strip() for c in cells):
                continue
            if len(cells) > len(header):
                raise UsageError(f"{label}: {len(cells)} cells but {len(header)} columns")
            rows.append((label, {h: c.strip() for h, c in zip(header, cells) if c.strip()}))
    except csv.Error as e:
        raise UsageError(f"{path} line {reader.line_num}: not readable CSV: {e}") from None
    return rows


def _job(number, label, row, base, outdir) -> Job:
    unknown = sorted(set(row) - set(FIELDS))
    if unknown:
        raise UsageError(f"{label}: unknown field(s) {', '.join(map(quoted, unknown))} "
                         f"(fields: {', '.join(FIELDS)})")
    missing = [k for k in REQUIRED if k not in row]
    if missing:
        raise UsageError(f"{label}: missing {', '.join(missing)}")
    values = {}
    for name, raw in row.items():
        try:
            values[name] = FIELDS[name][0](raw, name)
        except ValueError as e:
            raise UsageError(f"{label}: {e}") from None
    for name in ("output", "report"):
        if values.get(name) == "-":
            raise UsageError(f"{label}: {name} '-' (standard output) makes no sense for a batch")
    inside = lambda folder, name: None if values.get(name) is None else os.path.normpath(
        os.path.join(folder, values[name]))
    options = dict(OPTION_DEFAULTS)
    options.update({FIELDS[k][1]: v for k, v in values.items() if FIELDS[k][1] is not None})
    # As `stepcli transition`: no database unless --db DIR (or "bundled").
    db = values.get("db")
    options["db"] = None if values.get("no_db") or db is None else (
        api.default_database() if db == api.BUNDLED else inside(base, "db"))
    return Job(number, label, inside(base, "a"), inside(base, "b"), inside(outdir, "output"),
               inside(outdir, "report"), inside(base, "joint_map"), values.get("up"), values.get("units"),
               tuple(options.items()))


def _check_outputs(jobs, jobs_file, outdir) -> None:
    """Refuse, before any work and naming the row, a file written outside
    ``outdir`` (after resolving ``..``, absolute paths and symlinks), two
    files written to one path or to a folder of another, and a write over
    anything any job reads: its clips and joint map, a file inside its step
    database, or the jobs file (also through a symlink or a hard link)."""
    root = os.path.realpath(outdir)
    the_manifest = os.path.realpath(manifest.path_in(outdir))
    manifest_inode = _inode(the_manifest)
    written = {}  # real path -> (job label, path as given)
    for job in jobs:
        for field, path in (("output", job.output), ("report", job.report)):
            if path is None:
                continue
            real = os.path.realpath(path)
            if real == root or os.path.commonpath([root, real]) != root:
                raise UsageError(f"{job.label}: {field} {path} is outside the output folder {outdir}")
            if os.path.isdir(real):
                raise UsageError(f"{job.label}: {field} {path} is a folder")
            if real == the_manifest:
                raise UsageError(f"{job.label}: {field} {path} is the batch's manifest")
            if real in written:
                raise UsageError(f"{job.label}: {path} is also written by {written[real][0]}")
            written[real] = (job.label, path)
    # What is read: real path (and inode, for hard links) -> (reader, path as given).
    sources, inodes, databases = {}, {}, {}
    readers = [(job.label, p) for job in jobs for p in (job.a, job.b, job.joint_map) if p is not None]
    for label, source in [("the jobs file", str(jobs_file))] + readers:
        real = os.path.realpath(source)
        if real == the_manifest or (manifest_inode is not None and _inode(real) == manifest_inode):
            which = str(jobs_file) if label == "the jobs file" else label
            raise UsageError(f"{which}: {source} is the batch's manifest, which the batch rewrites")
        sources.setdefault(real, (label, source))
        if (inode := _inode(real)) is not None:
            inodes.setdefault(inode, (label, source))
    for job in jobs:
        db = dict(job.options).get("db")
        if isinstance(db, str):
            databases.setdefault(os.path.realpath(db), (job.label, db))
    for real, (label, path) in written.items():
        read = sources.get(real) or inodes.get(_inode(real))
        if read is not None:
            reader, source = read
            whose = "" if reader == label else f", read by {reader}"
            what = "the jobs file" if reader == "the jobs file" else "the input"
            raise UsageError(f"{label}: {path} would overwrite {what} {source}{whose}")
        folder = os.path.dirname(real)
        while True:
            if folder in written:
                other_label, other = written[folder]
                raise UsageError(f"{label}: {path} is inside {other}, the file {other_label} writes")
            if folder in databases:
                reader, db = databases[folder]
                raise UsageError(f"{label}: {path} is inside the step database {db} read by {reader}")
            if folder == os.path.dirname(folder):
                break
            folder = os.path.dirname(folder)


def _inode(path):
    """(device, inode) of an existing file, or None."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


# ---------------------------------------------------------------- workers

class Stopped(BaseException):
    """Raised inside a worker's job on SIGTERM, so the job unwinds and its
    atomic writes delete their temporary files; the worker then exits."""


STOP_WAIT_S = 10.0  # how long a stopped worker may take to unwind before it is killed


_clips = {}      # real path -> Motion, per worker process
_bodies = {}     # (real path, joint map, up, units) -> Body
_state = {"in_job": False}


def _init_worker(parent: int) -> None:
    """Worker set-up: Ctrl-C goes to the parent, which stops the workers with
    SIGTERM; the worker also stops (SIGTERM) when the parent ``parent`` dies.

    Workers are forked with SIGINT and SIGTERM blocked (:func:`run`), so a
    Ctrl-C while they start is ignored rather than a traceback of theirs, and
    a SIGTERM waits for its handler; both are unblocked here once set.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _on_sigterm)
    _stop_with_parent(parent)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    clear_cache()


PR_SET_PDEATHSIG = 1  # linux/prctl.h
PARENT_POLL_S = 1.0  # how often a worker without prctl looks for its parent


def _stop_with_parent(parent: int) -> None:
    """Have this process get SIGTERM when ``parent`` dies (killed with -9, say), so
    orphaned workers stop instead of running on: the kernel's parent-death
    signal on Linux, else a thread watching the parent process id."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        armed = libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) == 0
    except (OSError, AttributeError):  # not Linux
        armed = False
    if os.getppid() != parent:  # the parent died before the signal was armed
        os.kill(os.getpid(), signal.SIGTERM)
    if not armed:
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    os.kill(os.getpid(), signal.SIGTERM)


def clear_cache() -> None:
    """Forget the clips, bodies and step databases this process has read."""
    _clips.clear()
    _bodies.clear()
    api.forget_databases()


def _on_sigterm(signum, frame):
    if _state["in_job"]:
        raise Stopped()
    # Idle (perhaps inside the pool's queue, holding its lock): nothing of ours
    # is open; exit without touching the queue.
    os._exit(128 + signum)


def _clip(path):
    key = os.path.realpath(path)
    if key not in _clips:
        _clips[key] = io.load(path)
    return _clips[key]


def _body(path, joint_map, up, units):
    key = (os.path.realpath(path), joint_map and os.path.realpath(joint_map), up, units)
    if key not in _bodies:
        _bodies[key] = api.body_of(_clip(path), joint_map, up, units)
    return _bodies[key]


def run_job(job: Job) -> Outcome:
    """Do one job in this process (clips from the cache); errors become the Outcome's line."""
    _state["in_job"] = True
    start = time.perf_counter()
    error = None
    try:
        body = _body(job.at(job.a), job.at(job.joint_map), job.up, job.units)
        options = dict(job.options)
        found = {**options, "db": job.at(options["db"]) if options.get("db") not in (None, api.BUNDLED) else
                 options.get("db")}
        motion, rep = api.transition(_clip(job.at(job.a)), _clip(job.at(job.b)), body=body,
                                     inputs=api.recorded_inputs(job.a, job.b, options), **found)
        api.save_outputs(motion, rep, body, job.at(job.output), job.at(job.report), lock=False)  # the batch holds OUTDIR
    except StepcliError as e:
        error = str(e)
    except Exception as e:  # noqa: BLE001 -- one bad job must not stop the batch
        error = f"internal error: {type(e).__name__}: {e}"
    except Stopped:
        # Unwound: the atomic writes have deleted their temporary files. Exit
        # now rather than go back to the pool's queue, which the parent is
        # tearing down (a worker waiting there could block the others).
        os._exit(128 + signal.SIGTERM)
    finally:
        _state["in_job"] = False
    seconds = time.perf_counter() - start
    if error is not None:
        return Outcome(job.number, error=error, seconds=seconds)
    metres = rep["units"]["metres_per_unit"]
    s = rep["summary"]
    return Outcome(job.number, final_foot_error_m=s["final_foot_error"] * metres,
                   max_com_error_m=None if s["max_com_error"] is None else s["max_com_error"] * metres,
                   seconds=seconds)


class LocalPool:
    """The local engine: jobs in ``workers`` forked processes (default: one per core)."""

    def __init__(self, workers: int | None = None):
        self.workers = workers
        self.pool = None
        self.others = set()

    def run(self, jobs: list, done) -> None:
        """Run ``jobs``, calling ``done(outcome)`` in this thread as each one ends."""
        workers = max(1, min(self.workers or os.cpu_count() or 1, len(jobs)))
        self.others = set(multiprocessing.active_children())  # the caller's children, not ours to stop
        self.pool = ProcessPoolExecutor(max_workers=workers, initializer=_init_worker, initargs=(os.getpid(),),
                                        mp_context=multiprocessing.get_context("fork"))
        with _blocked_for_children():  # the first submit forks the workers
            futures = [self.pool.submit(run_job, job) for job in jobs]
        for future in as_completed(futures):
            done(future.result())
        self.pool.shutdown()

    def stop(self) -> None:
        """Cancel what has not started and stop the worker processes (a running job unwinds)."""
        if self.pool is None:
            return
        self.pool.shutdown(wait=False, cancel_futures=True)
        workers = [p for p in multiprocessing.active_children() if p not in self.others]
        for process in workers:
            process.terminate()
        for process in workers:
            process.join(STOP_WAIT_S)
            if process.is_alive():
                process.kill()  # its temporary file, if any, is swept by run()
                process.join()
        self.pool.shutdown(wait=True)


# ---------------------------------------------------------------- the batch

@dataclass
class Result:
    """A finished (or interrupted) batch: jobs, outcomes by job number, seconds, and the
    numbers of the jobs ``--resume`` skipped."""

    jobs: list
    outcomes: dict
    seconds: float
    skipped: tuple = ()

    @property
    def failed(self) -> list:
        return [o for o in self.outcomes.values() if o.error is not None]


def run(jobs: list, workers: int | None = None, quiet: bool = False, say=None, *, manifest_path=None,
        resume: bool = False, scheduler: str | None = None) -> Result:
    """Run ``jobs`` in ``workers`` local processes (default: one per core), or on the Dask
    cluster whose scheduler is at the address ``scheduler`` (:mod:`stepcli.cluster`).

    ``manifest_path``: the manifest to write, a line per job as it ends
    (:mod:`stepcli.manifest`); with ``resume``, the jobs its earlier version
    lists as done, whose hash is unchanged and whose outputs exist, are
    skipped. ``say(line)`` receives one line per failed job as it fails
    (stderr by default). A progress bar is drawn on stderr when it is a
    terminal and ``quiet`` is false. KeyboardInterrupt (SIGINT, or SIGTERM to
    this process) stops the workers, removes temporary files and is re-raised.
    """
    say = say or (lambda line: tqdm.write(line, file=sys.stderr))
    if scheduler is None:
        return _run(jobs, LocalPool(workers), quiet, say, manifest_path, resume)
    from . import cluster

    with cluster.Cluster(scheduler) as engine:  # connected first: nothing is written if it cannot be reached
        return _run(jobs, engine, quiet, say, manifest_path, resume)


def _run(jobs, engine, quiet, say, manifest_path, resume) -> Result:
    """The batch on ``engine`` (its ``run(jobs, done)`` and ``stop()``): folders, manifest,
    progress, failure lines, clean stops."""
    by_number = {job.number: job for job in jobs}
    _make_folders(jobs)
    with _holding(manifest_path):  # one batch at a time into OUTDIR
        start = time.perf_counter()
        book = None if manifest_path is None else manifest.Book(manifest_path, jobs, resume)
        todo = jobs if book is None else book.todo
        outcomes = {}

        def done(outcome: Outcome) -> None:
            outcomes[outcome.number] = outcome
            job = by_number[outcome.number]
            if book is not None:
                book.record(job, outcome.error, outcome.seconds)
            if outcome.error is not None:
                say(f"stepcli: job failed: {job.label} ({job.output}): {outcome.error}")
            bar.update()

        previous_int = signal.getsignal(signal.SIGINT)
        previous_term = signal.signal(signal.SIGTERM, _raise_interrupt)
        bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), unit="job", file=sys.stderr,
                   disable=quiet or not sys.stderr.isatty())
        try:
            if todo:
                engine.run(todo, done)
        except BaseException:
            signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the clean-up short
            engine.stop()
            raise
        finally:
            bar.close()
            # What a stopped or killed worker left; then the manifest, whole, in the jobs' order.
            atomic.remove_temporaries([p for job in jobs for p in (job.output, job.report) if p is not None])
            if book is not None:
                book.close()
            signal.signal(signal.SIGTERM, previous_term)
            signal.signal(signal.SIGINT, previous_int)
        skipped = tuple(job.number for job in book.skipped) if book is not None else ()
        return Result(jobs, outcomes, time.perf_counter() - start, skipped)


def _holding(manifest_path):
    """A hold on the batch's output folder, the manifest's (:func:`stepcli.io.atomic.hold_folder`)."""
    if manifest_path is None:
        return contextlib.nullcontext()
    outdir = os.path.dirname(os.path.abspath(manifest_path))
    _make_folder(outdir)
    return atomic.hold_folder(outdir)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt()


class _blocked_for_children:
    """Block SIGINT and SIGTERM in this thread meanwhile, so processes it forks
    start with both blocked (a forked child has only the forking thread, and
    its mask); :func:`_init_worker` unblocks them once its handlers are set.
    A signal for this process still reaches it through its other threads."""

    SIGNALS = {signal.SIGINT, signal.SIGTERM}

    def __enter__(self):
        self.old = signal.pthread_sigmask(signal.SIG_BLOCK, self.SIGNALS)

    def __exit__(self, *exc):
        signal.pthread_sigmask(signal.SIG_SETMASK, self.old)
        return False


def _make_folders(jobs) -> None:
    """Create the jobs' output folders; UsageError if one cannot be made or written, before any work."""
    for folder in sorted({os.path.dirname(os.path.abspath(p)) for job in jobs for p in (job.output, job.report) if p}):
        _make_folder(folder)


def _make_folder(folder) -> None:
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as e:
        raise UsageError(f"{folder}: cannot make the output folder: {e.strerror}") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UsageError(f"{folder}: the output folder is not writable")


def format_summary(result: Result) -> str:
    """One line: ok and failed counts, time, and the worst errors with their jobs (mm)."""
    done = [o for o in result.outcomes.values() if o.error is None]
    by_number = {job.number: job for job in result.jobs}
    skipped = f", {len(result.skipped)} skipped" if result.skipped else ""
    parts = [f"{len(done)} ok, {len(result.failed)} failed{skipped} of {len(result.jobs)} jobs "
             f"in {result.seconds:.1f} s"]
    for label, attribute in (("worst final foot error", "final_foot_error_m"),
                             ("worst COM error", "max_com_error_m")):
        measured = [o for o in done if getattr(o, attribute) is not None]
        if measured:
            worst = max(measured, key=lambda o: (getattr(o, attribute), -o.number))
            job = by_number[worst.number]
            parts.append(f"{label} {getattr(worst, attribute) * 1000:.3g} mm ({job.label}, {job.output})")
    return "batch: " + "; ".join(parts)
