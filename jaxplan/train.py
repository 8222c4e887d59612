"""`python -m jaxplan.train`: the same program as `jaxplan train` (`jaxplan.cli.train`)."""

import sys

from jaxplan.cli.train import main

if __name__ == "__main__":
    sys.exit(main())
