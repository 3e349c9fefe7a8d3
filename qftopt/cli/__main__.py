"""``python -m qftopt.cli``."""

import sys

from qftopt.cli.commands import main

if __name__ == "__main__":
    sys.exit(main())
