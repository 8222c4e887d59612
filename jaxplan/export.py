"""`python -m jaxplan.export`: the same program as `jaxplan export` (`jaxplan.cli.export`)."""

import sys

from jaxplan.cli.export import main

if __name__ == "__main__":
    sys.exit(main())
