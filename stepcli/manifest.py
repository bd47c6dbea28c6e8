"""A batch's manifest: ``OUTDIR/manifest.jsonl``, one JSON line per job, and what ``--resume`` reads back.

A line says what a job was (its inputs' paths, its options, a hash of both
and of the inputs' bytes, its output paths) and how it ended (``ok``,
``failed`` with a one-line error, or ``skipped``: done by an earlier run,
found by ``--resume``), with the job's own seconds. Fields in a fixed order;
the file is deterministic apart from ``seconds``.

While a batch runs, each finished job's line is appended to the file in one
``write``, after the job's outputs are in place, so a line ``ok`` always
means its files are complete; a run killed outright leaves whole lines and
at worst a torn last one, which :func:`read` ignores (its job runs again). At
the end (also after Ctrl-C) the file is rewritten atomically in the jobs'
order. docs/pipelines.md describes the fields.
"""

import hashlib
import json
import os
from dataclasses import dataclass, field

from . import __version__
from .errors import StepcliError, one_line
from .io import atomic, inputs

NAME = "manifest.jsonl"
DONE = ("ok", "skipped")  # statuses of a job whose outputs a later --resume may keep
SECONDS_DECIMALS = 3


def path_in(outdir) -> str:
    """The manifest's path in the batch's output folder."""
    return os.path.join(str(outdir), NAME)


def _inputs(job) -> dict:
    return {"a": job.a, "b": job.b, "joint_map": job.joint_map, "db": dict(job.options).get("db")}


def _options(job) -> dict:
    options = {k: v for k, v in job.options if k != "db"}
    return {**options, "up": job.up, "units": job.units}


def _outputs(job) -> list:
    return [p for p in (job.output, job.report) if p is not None]


@dataclass
class Digests:
    """sha256 of input files and step-database folders, each read once (by real path); None where
    one cannot be read (the job then fails on its own, with its own error, and is never skipped)."""

    known: dict = field(default_factory=dict)

    def of(self, path) -> str | None:
        if path is None:
            return ""
        real = os.path.realpath(path)
        if real not in self.known:
            try:
                self.known[real] = _folder_digest(real) if os.path.isdir(real) else _file_digest(real)
            except (StepcliError, OSError):
                self.known[real] = None
        return self.known[real]


def _file_digest(path) -> str:
    return hashlib.sha256(inputs.read_bytes(path)).hexdigest()


def _folder_digest(folder) -> str:
    """A step database's files: their paths inside the folder and their bytes."""
    digest = hashlib.sha256()
    for where, folders, names in os.walk(folder, onerror=_raise):
        folders.sort()
        for name in sorted(names):
            path = os.path.join(where, name)
            digest.update(f"{os.path.relpath(path, folder)}\0{_file_digest(path)}\0".encode())
    return digest.hexdigest()


def _raise(error: OSError):
    raise error


def job_hash(job, digests: Digests) -> str | None:
    """sha256 of the job's inputs (paths and bytes), options and outputs, and of stepcli's
    version; None when an input cannot be read."""
    described = _inputs(job)
    contents = {name: digests.of(path) for name, path in described.items()}
    if None in contents.values():
        return None
    material = {"stepcli": __version__, "inputs": described, "contents": contents, "options": _options(job),
                "outputs": _outputs(job)}
    return hashlib.sha256(json.dumps(material, sort_keys=True).encode()).hexdigest()


def line(job, hash_: str | None, status: str, error: str | None = None, seconds: float | None = None) -> str:
    """One manifest line (with its newline), fields in a fixed order."""
    entry = {"job": job.number, "label": job.label, "inputs": _inputs(job), "options": _options(job),
             "hash": hash_, "outputs": _outputs(job), "status": status,
             "error": None if error is None else one_line(error),
             "seconds": None if seconds is None else round(seconds, SECONDS_DECIMALS)}
    return json.dumps(entry, ensure_ascii=False) + "\n"


def read(path) -> list:
    """The entries (dicts) of a manifest, in file order; lines that are not whole entries (a torn
    last line, text from elsewhere) are left out, and a missing file has none (StepcliError if
    there is one that cannot be read)."""
    if not os.path.lexists(path):
        return []
    text = inputs.read_bytes(path, "manifest").decode("utf-8", errors="replace")
    entries = []
    for text_line in text.split("\n"):
        try:
            entry = json.loads(text_line)
        except (ValueError, RecursionError):
            continue
        if (isinstance(entry, dict) and isinstance(entry.get("hash"), str) and entry.get("status") in DONE + ("failed",)
                and isinstance(entry.get("outputs"), list)):
            entries.append(entry)
    return entries


class Book:
    """A batch's manifest while it runs: which jobs ``--resume`` skips, a line per job as it
    ends, the whole file in the jobs' order at :meth:`close`.

    Opening it replaces any earlier manifest (atomically) by the lines of the
    skipped jobs, so a run stopped at any point leaves a manifest that tells
    the next ``--resume`` everything finished so far.
    """

    def __init__(self, path, jobs: list, resume: bool = False):
        self.path = str(path)
        digests = Digests()
        self.hashes = {job.number: job_hash(job, digests) for job in jobs}
        done = {e["hash"] for e in read(self.path) if e["status"] in DONE} if resume else set()
        self.skipped = [job for job in jobs if self.hashes[job.number] in done
                        and all(os.path.isfile(p) for p in _outputs(job))]
        skipped = {job.number for job in self.skipped}
        self.todo = [job for job in jobs if job.number not in skipped]
        self.lines = {job.number: line(job, self.hashes[job.number], "skipped") for job in self.skipped}
        atomic.atomic_write_text(self.path, "".join(self.lines.values()))
        try:
            # O_NOFOLLOW: the file just renamed into place, never a symlink put there since.
            self.fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_NOFOLLOW | os.O_CLOEXEC)
        except OSError as e:
            raise StepcliError(f"{self.path}: cannot write: {e.strerror}") from None

    def record(self, job, error: str | None, seconds: float | None) -> None:
        """Append the line of a job that has ended (its outputs are in place, or it failed)."""
        text = line(job, self.hashes[job.number], "failed" if error is not None else "ok", error, seconds)
        self.lines[job.number] = text
        data = text.encode("utf-8")
        try:
            # A line in one write (the loop is for a short write): a crash leaves whole
            # lines and at most a torn last one.
            while data:
                data = data[os.write(self.fd, data):]
        except OSError as e:
            raise StepcliError(f"{self.path}: cannot write: {e.strerror}") from None

    def close(self) -> None:
        """Rewrite the manifest atomically with every line in the jobs' order."""
        os.close(self.fd)
        atomic.atomic_write_text(self.path, "".join(self.lines[n] for n in sorted(self.lines)))
