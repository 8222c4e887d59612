"""The command line: `jaxplan train | evaluate | sweep | export | plot`, each also `python -m jaxplan.<name>`.

Every program shares `jaxplan.cli.common`: one-line errors with exit code 2, the member flag, --config files.
"""

from __future__ import annotations

import importlib
import sys

COMMANDS = {
    "train": "train a DQN or PQN planner: progress, metrics, checkpoints, a validation check",
    "evaluate": "policies and classical planners on the same held-out episodes, with videos",
    "sweep": "a grid of hyperparameters trained in one program, scored on validation",
    "export": "a trained policy as serialized JAX programs for a robot",
    "plot": "a run's training curves as PNGs",
}


def usage() -> str:
    width = max(map(len, COMMANDS))
    lines = ["usage: jaxplan COMMAND [ARGS...]", "", "commands:"]
    lines += [f"  {name:<{width}}  {text}" for name, text in COMMANDS.items()]
    lines += ["", "jaxplan COMMAND --help tells a command's flags."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """`jaxplan COMMAND ...`: run one program with the rest of the arguments."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(usage())
        return 0
    if argv[0] == "--version":
        from jaxplan import __version__

        print(f"jaxplan {__version__}")
        return 0
    command, rest = argv[0], argv[1:]
    if command not in COMMANDS:
        sys.stderr.write(f"error: unknown command {command!r}; choose from {', '.join(COMMANDS)}\n")
        return 2
    return importlib.import_module(f"jaxplan.cli.{command}").main(rest)
