"""``python -m drillstring_stability``: see :mod:`drillstring_stability.cli`."""
import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
