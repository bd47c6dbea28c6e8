"""Reading input files from others: regular files only, bounded in size.

A path may name anything: a symlink to ``/dev/zero`` (endless), a FIFO (a
plain ``open`` waits for a writer forever), a folder, a file of gigabytes.
:func:`read_bytes` opens without blocking, refuses what is not a regular
file and what is larger than :data:`stepcli.limits.FILE_MB`, and only then
reads; every reader of clips, jobs files, joint maps, reports and step
database indexes goes through it (JSON ones by :func:`read_json`).
"""

import json
import os
import stat

from .. import limits
from ..errors import StepcliError, quoted


class InputError(StepcliError):
    """A file that cannot be read; ``problem`` without the path, for callers that name the file their way."""

    def __init__(self, path, problem: str, exit_code: int = 1):
        super().__init__(f"{path}: {problem}", exit_code)
        self.path, self.problem = path, problem


def read_bytes(path, what: str = "file", exit_code: int = 1) -> bytes:
    """The bytes of the regular file ``path``; InputError (``exit_code``) naming
    the file otherwise. ``what`` names the file in "cannot read <what>" messages."""
    try:
        fd = os.open(os.fspath(path), os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except (OSError, ValueError) as e:  # ValueError: a path with a NUL byte
        raise InputError(path, f"cannot read {what}: {getattr(e, 'strerror', None) or e}", exit_code) from None
    st = os.fstat(fd)
    try:
        _check_kind(path, st, what, exit_code)  # before fdopen, which refuses a folder's fd itself, wordlessly
    except InputError:
        os.close(fd)
        raise
    with os.fdopen(fd, "rb") as f:
        limit = int(limits.FILE_MB.value() * 2**20)
        try:
            # A read of n bytes takes an n-byte buffer first: the file's size, not the limit.
            data = f.read(min(st.st_size, limit) + 1)
            if len(data) > st.st_size:  # it grew since fstat: on to the limit, and one byte past it
                data += f.read(limit + 1 - len(data))
        except OSError as e:
            raise InputError(path, f"cannot read {what}: {e.strerror}", exit_code) from None
        if len(data) > limit:
            raise InputError(path, limits.FILE_MB.exceeded("the file grew while it was read"), exit_code)
    return data


def read_text(path, what: str = "file", exit_code: int = 1) -> str:
    """A regular file's text (UTF-8, an optional BOM dropped); InputError naming the line of an invalid byte."""
    data = read_bytes(path, what, exit_code)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        raise InputError(path, f"line {line}: not UTF-8 text", exit_code) from None


def json_value(text: str):
    """``json.loads(text)``, with JSON nested deeper than Python's recursion limit and an
    object with a key twice (which json.loads would read as its last value, silently)
    ValueErrors too, so a caller words one kind of error."""
    try:
        return json.loads(text, object_pairs_hook=_unique_keys)
    except RecursionError:
        raise ValueError("JSON nested too deeply") from None


def _unique_keys(pairs: list) -> dict:
    out = dict(pairs)
    if len(out) != len(pairs):
        seen = set()
        twice = next(k for k, _ in pairs if k in seen or seen.add(k))
        raise ValueError(f"the key {quoted(twice)} appears twice in one object")
    return out


def read_json(path, what: str = "file", exit_code: int = 1):
    """The JSON value of a regular file (:func:`read_text`'s checks, InputError);
    ValueError for text that is not JSON (:func:`json_value`)."""
    return json_value(read_text(path, what, exit_code))


def _check_kind(path, st, what, exit_code) -> None:
    """InputError unless the stat result ``st`` is a regular file within the size limit."""
    if stat.S_ISDIR(st.st_mode):
        raise InputError(path, f"cannot read {what}: it is a folder", exit_code)
    if not stat.S_ISREG(st.st_mode):
        raise InputError(path, "not a regular file (a device, FIFO or socket is never read)", exit_code)
    if st.st_size > limits.FILE_MB.value() * 2**20:
        size = limits.number(st.st_size / 2**20)
        raise InputError(path, limits.FILE_MB.exceeded(f"the file is {size} MB"), exit_code)
