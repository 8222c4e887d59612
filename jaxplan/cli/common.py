"""What every command-line program shares: one-line errors with exit code 2, the member argument, --config files.

Bad input ends with one line on stderr (`error: ...`) and exit code 2, never a usage dump or a traceback:
`OneLineParser` does it for the flags, `one_line_errors` for what the flags name (files, folders, ranges).
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import sys
from collections.abc import Callable

from jaxplan.deploy.methods import CHOSEN  # the member the run's own validation check ranks first
from jaxplan.deploy.run_policy import ENSEMBLE  # every member's mean Q, one policy
from jaxplan.training import checkpoint, stopping

USER_ERRORS = (ValueError, OSError)


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (`error: ...`) and exit code 2, not a usage dump."""

    def error(self, message: str) -> None:  # noqa: D401
        sys.stderr.write(f"error: {message}\n")
        sys.exit(2)


def fail(error: BaseException | str) -> int:
    """Write `error` as one line on stderr; the exit code of bad input, 2."""
    text = str(error).splitlines()[0] if str(error) else type(error).__name__
    sys.stderr.write(f"error: {text}\n")
    return 2


def one_line_errors(main: Callable[..., int]) -> Callable[..., int]:
    """`main` with the user's errors (ValueError, OSError) turned into one line on stderr and exit code 2."""

    @functools.wraps(main)
    def wrapped(*args, **kwargs) -> int:
        try:
            return main(*args, **kwargs)
        except USER_ERRORS as error:
            return fail(error)

    return wrapped


def releasing(run: Callable[[argparse.Namespace, list], int], args: argparse.Namespace) -> int:
    """`run(args, held)`, then every lock `run` appended to `held` released, however it ended (a run folder's
    one-writer lock, `jaxplan.training.run_folder.hold`)."""
    held: list = []
    try:
        return run(args, held)
    except KeyboardInterrupt:  # Ctrl-C before or after the training loop, where nothing is left to save
        sys.stderr.write("interrupted\n")
        return 130
    finally:
        for lock in held:
            lock.release()


ENDED_EARLY = (stopping.Stopped, checkpoint.WriteFailed, KeyboardInterrupt)


def ended_early(error: BaseException, run_dir: str, command: str = "train") -> int:
    """One line and the exit code for a run that ended before it finished (`ENDED_EARLY`): stopped by a signal
    after writing a checkpoint (143 for SIGTERM, 130 for SIGINT), a second Ctrl-C (130), or a write the disk
    refused (2); each names the last complete checkpoint and how to continue."""
    if isinstance(error, stopping.Stopped):
        sys.stderr.write(f"{error}\n")
        return error.code
    ckpt_dir = os.path.join(run_dir, "checkpoints")
    last = checkpoint.latest_step(ckpt_dir)
    kept = (f"the last complete checkpoint is {ckpt_dir}/{last}; continue with: jaxplan {command} --resume {run_dir}"
            if last is not None else "no checkpoint was complete")
    if isinstance(error, KeyboardInterrupt):
        sys.stderr.write(f"interrupted without a checkpoint of the chunk; {kept}\n")
        return 130
    sys.stderr.write(f"error: {str(error).splitlines()[0]}; {kept}\n")
    return 2


def member(text: str, allowed: tuple[str, ...] = ("all", ENSEMBLE, CHOSEN)) -> int | str:
    """--seed-index: a member's index (an integer >= 0) or one of `allowed`'s words."""
    if text in allowed:
        return text
    try:
        index = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"an integer >= 0 or one of {', '.join(allowed)}, got {text!r}") from None
    if index < 0:
        raise argparse.ArgumentTypeError(f"an integer >= 0 or one of {', '.join(allowed)}, got {index}")
    return index


def add_member_argument(parser: argparse.ArgumentParser, allowed: tuple[str, ...] = ("all", ENSEMBLE, CHOSEN),
                        default: int | str = 0) -> None:
    """The --seed-index flag, the same in every program that reads a run's members."""
    words = {"all": "all (each member its own column)", ENSEMBLE: f"{ENSEMBLE} (every member's mean Q, one policy)",
             CHOSEN: f"{CHOSEN} (the member the run's own validation check ranks first)"}
    parser.add_argument("--seed-index", type=functools.partial(member, allowed=allowed), default=default,
                        help="which member of a multi-seed run: an index, " + ", ".join(words[w] for w in allowed))


def _json_without_repeats(pairs: list[tuple[str, object]]) -> dict:
    """A JSON object, refusing a key given twice (json would keep the last silently)."""
    keys = [key for key, _ in pairs]
    repeated = sorted({key for key in keys if keys.count(key) > 1})
    if repeated:
        raise ValueError(f"field(s) {repeated} given more than once")
    return dict(pairs)


def _yaml_without_repeats(text: str) -> object:
    """YAML's safe load, refusing a key given twice in one mapping (PyYAML keeps the last silently)."""
    import yaml

    class Loader(yaml.SafeLoader):
        pass

    def mapping(loader: yaml.SafeLoader, node: yaml.MappingNode) -> dict:
        keys = [loader.construct_object(key, deep=True) for key, _ in node.value]
        repeated = sorted({str(key) for key in keys if keys.count(key) > 1})
        if repeated:
            raise ValueError(f"field(s) {repeated} given more than once (line {node.start_mark.line + 1})")
        return loader.construct_mapping(node, deep=True)

    Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, mapping)
    try:
        return yaml.load(text, Loader=Loader)  # noqa: S506 -- a SafeLoader subclass
    except yaml.YAMLError as error:
        raise ValueError(str(error).replace("\n", " ")) from error


def read_config_file(path: str) -> dict:
    """A --config file's fields: JSON (a run's config.json) or YAML."""
    try:
        with open(path) as f:
            text = f.read()
        if path.endswith((".yaml", ".yml")):
            values = _yaml_without_repeats(text)
        else:
            values = json.loads(text, object_pairs_hook=_json_without_repeats)
    except (OSError, ValueError) as error:  # JSON's parse errors are ValueErrors
        raise ValueError(f"--config {path}: {getattr(error, 'strerror', None) or error}") from error
    if not isinstance(values, dict):
        raise ValueError(f"--config {path}: expected a mapping of TrainConfig fields, got {type(values).__name__}")
    return values
