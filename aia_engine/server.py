"""`python -m aia_engine.server`: the engine process (aia_engine.engine, whose package docstring
describes it; its command line is aia_engine.engine.cli)."""

import sys

from aia_engine.engine.cli import build_parser, main

__all__ = ["build_parser", "main"]

if __name__ == "__main__":
    sys.exit(main())
