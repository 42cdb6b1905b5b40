import sys

from ifl_hybrid.cli import main

sys.exit(main())
