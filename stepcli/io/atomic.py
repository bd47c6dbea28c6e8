"""Writing files so that no reader ever sees half of one, and a command's outputs appear together.

A :class:`Transaction` holds the outputs of one command (a clip, its report,
its plot): each is written to a temporary file ``.NAME.RANDOM.tmp`` in its
destination folder as soon as it is ready, and only once every one has been
written are they all renamed into place, with SIGINT and SIGTERM held back
for those few renames (:class:`signals_held`), so an interruption or an error (a full disk, a
missing folder, a plot that cannot be drawn) leaves all of the old files or
all of the new ones, never a clip without its report. On failure the
temporary files are removed.

Two commands writing the same files at once (``transition -o same.bvh
--report same.json`` twice) must not leave one's clip beside the other's
report, so the renames run with each destination folder locked (``flock``,
released the moment they are done): the second command's renames wait for the
first's, and its files replace all of the first's. A batch holds its output
folder for its whole run (:func:`hold_folder`), so a second batch into it is
refused, and a command writing there meanwhile waits at most LOCK_WAIT_S.

New files get the mode the umask gives (0666 minus the umask, as any program
creating a file); a replaced file keeps its mode. ``-`` as a path means
standard output, written at commit, before the renames; a short write there
is an error and a closed pipe is :class:`BrokenPipeError`.
"""

import contextlib
import errno
import fcntl
import os
import secrets
import signal
import stat
import sys
import threading
import time

from ..errors import StepcliError

TEMP_SUFFIX = ".tmp"
TEMP_NAME_CHARS = 200  # of the destination's name kept in a temporary file's (a name has at most 255 bytes)
LOCK_WAIT_S = 10.0  # the longest a command's renames wait for another's hold on their folder
_HELD = {}  # real path of a folder -> descriptor: folders this process holds (a batch's output folder)


class Transaction:
    """Files written together: ``with Transaction() as t: t.write_bytes(path, data) ...``.

    Leaving the block normally commits (renames every file into place);
    leaving it by an exception aborts (removes the temporary files) and
    re-raises. Write errors are StepcliError (exit 1) naming the file.
    """

    def __init__(self, lock: bool = True):
        self._files = []  # (temporary path, destination path)
        self._stdout = []  # bytes for standard output, written at commit
        self.lock = lock  # lock the destination folders for the renames (a batch's jobs: their batch holds it)

    def __enter__(self):
        return self

    def __exit__(self, kind, value, traceback):
        if kind is None:
            self.commit()
        else:
            self.abort()
        return False

    def write_text(self, path, text: str) -> None:
        """Write ``text`` as UTF-8 (LF line ends as given) to ``path`` at commit."""
        self.write_bytes(path, text.encode("utf-8"))

    def write_bytes(self, path, data: bytes) -> None:
        """Write ``data`` to a temporary file beside ``path`` now; rename it at commit."""
        if str(path) == "-":
            self._stdout.append(data)
            return
        path = os.fspath(path)
        tmp = temp_path(path, secrets.token_hex(4))
        try:
            # 0o666: the umask decides a new file's mode, as for any program creating one.
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o666)
        except OSError as e:
            raise _write_error(path, e) from None
        self._files.append((tmp, path))
        try:
            _write_all(fd, data)
            _keep_mode(fd, path)
        except OSError as e:
            raise _write_error(path, e) from None
        finally:
            os.close(fd)

    def commit(self) -> None:
        """Standard output first, then every file renamed into place (signals held back meanwhile)."""
        try:
            for data in self._stdout:
                write_stdout(data)
            folders = [os.path.dirname(os.path.abspath(path)) for _, path in self._files] if self.lock else []
            with folders_locked(folders), signals_held():
                for tmp, path in self._files:
                    try:
                        os.replace(tmp, path)
                    except OSError as e:
                        raise _write_error(path, e) from None
        except BaseException:
            self.abort()
            raise
        self._files, self._stdout = [], []

    def abort(self) -> None:
        """Remove the temporary files not yet renamed into place."""
        for tmp, _ in self._files:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
        self._files, self._stdout = [], []


def temp_path(path, token: str) -> str:
    """The temporary file beside ``path`` for the random ``token`` (hex digits: no dot)."""
    folder, name = os.path.split(os.path.abspath(os.fspath(path)))
    return os.path.join(folder, "." + name[:TEMP_NAME_CHARS] + "." + token + TEMP_SUFFIX)


def remove_temporaries(paths) -> None:
    """Delete every temporary file beside the destinations ``paths`` (left by a
    writer that was stopped or killed), listing each folder once however many
    destinations it holds."""
    starts = {}  # folder -> the temporary names' beginnings of its destinations
    for path in paths:
        folder, name = os.path.split(os.path.abspath(os.fspath(path)))
        starts.setdefault(folder, set()).add("." + name[:TEMP_NAME_CHARS] + ".")
    for folder, wanted in starts.items():
        try:
            names = os.listdir(folder)
        except OSError:
            continue
        for name in names:
            stem = name[: -len(TEMP_SUFFIX)]
            if name.endswith(TEMP_SUFFIX) and stem[: stem.rfind(".") + 1] in wanted:
                try:
                    os.unlink(os.path.join(folder, name))
                except FileNotFoundError:
                    pass


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8, LF line ends); ``-`` is stdout."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (a one-file :class:`Transaction`); ``-`` writes to standard output."""
    with Transaction() as t:
        t.write_bytes(path, data)


@contextlib.contextmanager
def folders_locked(folders, wait_s: float = LOCK_WAIT_S):
    """Hold an exclusive lock on each of ``folders`` for the block (in one order, so two commands
    cannot wait for each other; those this process holds already are left out). StepcliError when
    one stays held by another process for ``wait_s``; a filesystem without locks locks nothing."""
    fds = []
    try:
        for folder in sorted({os.path.realpath(f) for f in folders} - set(_HELD)):
            fd = _locked(folder, wait_s)
            if fd is not None:
                fds.append(fd)
        yield
    finally:
        for fd in fds:
            os.close(fd)


@contextlib.contextmanager
def hold_folder(folder):
    """Hold ``folder`` (a batch's output folder) for the block: StepcliError at once when another
    process holds it; meanwhile this process's own renames there need no lock (its forked
    workers' neither)."""
    real = os.path.realpath(folder)
    fd = _locked(real, 0.0, f"{folder}: another stepcli batch is writing into this folder; wait for it to end "
                            "or give another -o (two batches into one folder would mix their files)")
    _HELD[real] = fd
    try:
        yield
    finally:
        del _HELD[real]
        if fd is not None:
            os.close(fd)


def _locked(folder: str, wait_s: float, busy: str | None = None) -> int | None:
    """A descriptor of ``folder`` holding its exclusive flock, waiting up to ``wait_s`` for it (then
    StepcliError ``busy``); None where it cannot be opened or locked (the rename says what is wrong)."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return None
    deadline = time.monotonic() + wait_s
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return fd
        except BlockingIOError:
            if time.monotonic() >= deadline:
                os.close(fd)
                raise StepcliError(busy or f"{folder}: another stepcli command has held this folder for "
                                           f"{wait_s:g} s (a batch writing into it?): try again when it has ended")
            time.sleep(0.005)
        except OSError:  # no locks on this filesystem
            os.close(fd)
            return None


def write_stdout(data: bytes) -> None:
    """Write ``data`` to standard output, all of it: a short write is StepcliError
    (exit 1, e.g. a full disk), a closed pipe BrokenPipeError."""
    out = sys.stdout.buffer
    sys.stdout.flush()
    view = memoryview(data)
    try:
        while view:
            # BufferedWriter.write can return less than it was given when the
            # pipe or disk fails part way; writing the rest then raises the error.
            written = out.write(view)
            if not written:
                raise OSError(errno.EIO, "short write")
            view = view[written:]
        out.flush()
    except BrokenPipeError:
        raise
    except OSError as e:
        raise StepcliError(f"standard output: cannot write: {e.strerror or e}") from None


def _write_all(fd, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def _keep_mode(fd, path) -> None:
    """Give the temporary file the mode of the file it replaces, if any."""
    try:
        old = os.stat(path)
    except OSError:
        return
    if stat.S_ISREG(old.st_mode):
        os.fchmod(fd, stat.S_IMODE(old.st_mode))


def _write_error(path, e: OSError) -> StepcliError:
    return StepcliError(f"{path}: cannot write: {e.strerror or e}")


class signals_held:
    """Hold SIGINT and SIGTERM back while the block runs, then act on the first
    that came as its handler would have: a run of renames is not cut in two.

    The Python handlers are swapped for a recorder (blocking the signals with
    pthread_sigmask would not do: the kernel hands a process's signal to any
    thread not blocking it, numpy's among them, and Python then runs the
    handler in the main thread anyway). Only the main thread can set
    handlers; elsewhere this does nothing.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __enter__(self):
        self.caught, self.old = [], {}
        if threading.current_thread() is threading.main_thread():
            self.old = {s: signal.signal(s, self._record) for s in self.SIGNALS}
        return self

    def _record(self, signum, frame):
        self.caught.append(signum)

    def __exit__(self, *exc):
        for signum, handler in self.old.items():
            signal.signal(signum, handler)
        if self.caught:
            signum = self.caught[0]
            handler = self.old[signum]
            if callable(handler):
                handler(signum, None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(signum)
        return False
