"""``python -m ifl_hybrid.native``: build the native kernels and say where they are."""

import sys

from ifl_hybrid.native import main

sys.exit(main())
