"""stepcli: stepping transitions between standing motion-capture clips.

Implements Wu, Medina & Zordan, "Simple Steps for Simply Stepping" (ISVC 2008).
The library face is :mod:`stepcli.api`; the command line is :mod:`stepcli.cli`.
"""

__version__ = "0.1.0"
