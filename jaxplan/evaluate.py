"""`python -m jaxplan.evaluate`: the same program as `jaxplan evaluate` (`jaxplan.cli.evaluate`)."""

import sys

from jaxplan.cli.evaluate import main

if __name__ == "__main__":
    sys.exit(main())
