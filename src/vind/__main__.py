"""``python -m vind`` runs the ``vind`` command."""

import sys

from vind.cli.main import main

sys.exit(main())
