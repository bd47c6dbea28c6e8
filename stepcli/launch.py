"""The ``stepcli`` console script and ``python -m stepcli``.

Kept apart from :mod:`stepcli.cli` so that Ctrl-C while numpy, click and the
package are still being imported (the first half second) ends with the same
one line and exit status 130 as an interrupt later on, not a traceback: from
the moment this module runs, Ctrl-C and SIGTERM are only noted until the
command line is imported, and acted on then. (Raised in the middle of an
import, a KeyboardInterrupt can surface as anything: numpy's C extensions
turn an exception during their ``import_array`` into an ImportError.) What
happens before this module runs is Python's own start-up, a few tens of
milliseconds: an interrupt there ends the way Python ends it.
"""

import signal
import sys

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_noted = []


def _note(signum, frame):
    _noted.append(signum)


_previous = {s: signal.signal(s, _note) for s in SIGNALS}


def entry():
    """Import the command line, run it, exit with its status.

    Once the command has returned its outputs are complete (or gone) and its
    status is known, so Ctrl-C and SIGTERM are ignored from then on: one
    arriving while Python shuts down (its exit handlers take a moment) would
    otherwise print a traceback or turn a finished run into a killed one.
    """
    try:
        from .cli import main
    finally:
        for s, handler in _previous.items():
            signal.signal(s, handler)
    if _noted:
        sys.stderr.write("stepcli: interrupted\n")
        sys.exit(130)
    try:
        code = main()
    except KeyboardInterrupt:  # in the instant between main's own handling and the lines below
        sys.stderr.write("stepcli: interrupted\n")
        code = 130
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    sys.exit(code)
