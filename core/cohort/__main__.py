"""``python -m core.cohort run|atlas ...`` (see :func:`core.cohort.cli.main`)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
