"""`python -m jaxplan`: the same as the `jaxplan` command."""

import sys

from jaxplan.cli import main

if __name__ == "__main__":
    sys.exit(main())
