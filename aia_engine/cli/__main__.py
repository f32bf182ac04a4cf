"""`python -m aia_engine.cli`: the same as `aia`."""

import sys

from aia_engine.cli import main

sys.exit(main())
