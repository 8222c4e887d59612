"""`python -m jaxplan.plot`: the same program as `jaxplan plot` (`jaxplan.cli.plot`)."""

import sys

from jaxplan.cli.plot import main

if __name__ == "__main__":
    sys.exit(main())
