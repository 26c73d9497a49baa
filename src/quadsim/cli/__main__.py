"""``python -m quadsim.cli``: the ``quadsim`` command."""

import sys

from quadsim.cli import main

if __name__ == "__main__":
    sys.exit(main())
