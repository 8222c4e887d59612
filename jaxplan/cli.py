"""What every command-line program shares: bad input ends with one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import sys


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (`error: ...`) and exit code 2, not a usage dump."""

    def error(self, message: str) -> None:  # noqa: D401
        sys.stderr.write(f"error: {message}\n")
        sys.exit(2)
