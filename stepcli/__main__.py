"""``python -m stepcli`` runs the command line."""

from .cli import entry

entry()
