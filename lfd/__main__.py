"""``python -m lfd`` runs the CLI."""

from lfd.cli import run

run()
