"""``python -m stepcli`` runs the command line."""

from .launch import entry

entry()
