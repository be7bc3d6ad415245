"""``python -m lfd`` runs the CLI."""

import sys

from lfd.cli import main

sys.exit(main())
