"""``python -m sccopt`` runs the command-line interface."""

import sys

from sccopt.cli import main

sys.exit(main())
