"""``python -m ifl_hybrid``: the ``ifl-hybrid`` command line."""

import sys

from ifl_hybrid.cli import main

sys.exit(main())
