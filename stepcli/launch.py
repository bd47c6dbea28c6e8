"""The ``stepcli`` console script and ``python -m stepcli``.

Kept apart from :mod:`stepcli.cli` so that Ctrl-C while numpy, scipy and the
package are still being imported (the first half second) ends with the same
one line and exit status 130 as an interrupt later on, not a traceback.
"""

import sys


def entry():
    """Import the command line, run it, exit with its status."""
    try:
        from .cli import main
    except KeyboardInterrupt:
        sys.stderr.write("stepcli: interrupted\n")
        sys.exit(130)
    sys.exit(main())
