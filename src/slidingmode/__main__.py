"""``python -m slidingmode``: the same command-line interface as ``slidingmode``."""

import sys

from slidingmode.cli import main

if __name__ == "__main__":
    sys.exit(main())
