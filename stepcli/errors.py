"""Errors the command line turns into one-line messages and exit codes."""


class StepcliError(Exception):
    """A problem with the user's data or request; the message is shown as is.

    ``exit_code`` is 1 for bad data (a malformed file, an unreachable target)
    and 2 for bad usage (an option out of range).
    """

    exit_code = 1

    def __init__(self, message: str, exit_code: int | None = None):
        super().__init__(message)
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
