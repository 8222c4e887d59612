"""`python -m jaxplan.sweep`: the same program as `jaxplan sweep` (`jaxplan.cli.sweep`)."""

import sys

from jaxplan.cli.sweep import main

if __name__ == "__main__":
    sys.exit(main())
