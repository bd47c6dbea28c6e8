"""Errors the command line turns into one-line messages and exit codes, and
the one way untrusted text (names, values, paths from files) enters a message."""

import unicodedata

QUOTE_LIMIT = 200  # characters of one piece of untrusted text kept in a message
MESSAGE_LIMIT = 2000  # characters of a whole message (a net for text quoted without quoted())


def printable(text: str) -> str:
    """``text`` with control characters (terminal escapes, line breaks, bidi
    overrides, NUL) written as Python escapes, so a message stays one
    harmless line on any terminal."""
    text = str(text)
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else _escape(c) for c in text)


def _escape(c: str) -> str:
    if c == " ":
        return c
    if unicodedata.category(c) == "Zs":  # odd spaces print as themselves
        return c
    n = ord(c)
    return f"\\x{n:02x}" if n < 0x100 else f"\\u{n:04x}" if n < 0x10000 else f"\\U{n:08x}"


def shorten(text: str, limit: int) -> str:
    """``text`` cut to about ``limit`` characters, saying how much was left out."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text) - limit} more characters)"


def quoted(text, limit: int = QUOTE_LIMIT) -> str:
    """Untrusted ``text`` for a message: escaped, cut to ``limit`` characters, in single quotes."""
    return f"'{shorten(printable(str(text)), limit)}'"


def one_line(message) -> str:
    """A whole message made safe to print: escaped and at most about MESSAGE_LIMIT characters."""
    return shorten(printable(str(message)), MESSAGE_LIMIT)


class StepcliError(Exception):
    """A problem with the user's data or request; the message is shown as is
    (escaped and capped by :func:`one_line`).

    ``exit_code`` is 1 for bad data (a malformed file, an unreachable target)
    and 2 for bad usage (an option out of range).
    """

    exit_code = 1

    def __init__(self, message: str, exit_code: int | None = None):
        super().__init__(one_line(message))
        if exit_code is not None:
            self.exit_code = exit_code

    def reworded(self, text: str) -> "StepcliError":
        """An error of the same kind (usage or data) and exit code with the message ``text``."""
        kind = UsageError if isinstance(self, UsageError) else StepcliError
        return kind(text, self.exit_code)

    def naming(self, path) -> "StepcliError":
        """This error with its message prefixed by ``path``, unless it names it already (or ``path`` is None)."""
        return self if path is None or str(path) in str(self) else self.reworded(f"{path}: {self}")


class BVHError(StepcliError):
    """A BVH file that cannot be read; the message names the file and line."""

    def __init__(self, path, line: int | None, problem: str):
        where = f"{path}:{line}" if line is not None else f"{path}"
        super().__init__(f"{where}: {problem}")
        self.path, self.line, self.problem = path, line, problem


class UsageError(StepcliError):
    """A request that does not make sense whatever the data (exit code 2)."""

    exit_code = 2
