"""Checkpoints of a whole TrainState with orbax-checkpoint, each step one unit with the params files beside it.

A checkpoint step is written in three parts, in this order:
1. the TrainState (`save_state`): orbax writes it into a temporary folder and renames it when complete;
2. the files that belong to the step (`save_params`: the Q-network's parameters alone, `params/<step>.msgpack`
   in the run folder, flax's msgpack of plain dicts of arrays with its own digest; what evaluation, export and
   a robot need, a few MB against the TrainState's replay and optimiser);
3. the step's record (`commit`): `<step>.sha256`, JSON with the SHA-256 of the state's files and of each file
   of part 2, written atomically last.
A step is complete when its record exists; a crash anywhere before leaves a step without one, which
`tidy` removes before a resume trains (and evaluation never reads). A complete step that does not match its
record is corrupt: a resume sets it aside (`restore_latest(..., set_aside=...)`) and continues from the newest
intact one. Orbax writes sharded arrays as the global arrays they are (every process its own shards) and
restores into whatever sharding `like` has: a run saved on 4 devices resumes on 1
(`jaxplan.training.distributed`). Nothing is pickled. Parameter names are the same for every conv
implementation and dtype, so either artifact loads into any of them.
"""

from __future__ import annotations

import gc
import hashlib
import json
import logging
import os
import re
import shutil
import signal
import sys
import warnings
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp
from flax import serialization

KILL_AT = "JAXPLAN_KILL_AT"
"""An environment variable naming a moment of a checkpoint's writing (`crash_point`) at which the process kills
itself with SIGKILL: how the tests and benchmarks/kill_loop.py crash a run exactly there."""


def crash_point(name: str) -> None:
    """Die here, as a kill -9 would, when $JAXPLAN_KILL_AT is `name` (and nothing otherwise)."""
    if os.environ.get(KILL_AT) == name:
        os.kill(os.getpid(), signal.SIGKILL)


def _manager(directory: str, keep: int = 3) -> ocp.CheckpointManager:
    options = ocp.CheckpointManagerOptions(max_to_keep=keep, enable_async_checkpointing=False,
                                           cleanup_tmp_directories=True)
    return ocp.CheckpointManager(os.path.abspath(directory), options=options, item_names=("state", "meta"))


class WriteFailed(OSError):
    """Writing a checkpoint, a params file or a run's record failed (a full disk, a lost mount): one line naming
    the path and the free space there."""


def _first_os_error(error: BaseException) -> BaseException:
    """The OSError at the root of `error` (orbax and tensorstore wrap them), else `error`."""
    seen, node = set(), error
    while node is not None and id(node) not in seen:
        if isinstance(node, OSError):
            return node
        seen.add(id(node))
        node = node.__cause__ or node.__context__
    return error


def free_space(path: str) -> str:
    """The free space on the disk holding `path` (its nearest existing folder), e.g. '12.3 MB free'."""
    folder = os.path.abspath(path)
    while not os.path.exists(folder):
        folder = os.path.dirname(folder)
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return "free space unknown"
    return f"{free / 1e6:.1f} MB free" if free < 1e9 else f"{free / 1e9:.1f} GB free"


def write_failed(path: str, error: BaseException) -> WriteFailed:
    """`error` (raised writing `path`) as one line: the path, the reason, the free space there. Tensorstore's
    errors (orbax's arrays) are ValueErrors carrying the OS's error code, which names the reason."""
    root = _first_os_error(error)
    code = re.search(r"os_error_code='?(\d+)", str(root))
    reason = (getattr(root, "strerror", None) or (os.strerror(int(code.group(1))) if code else None)
              or (str(root).splitlines()[0] if str(root) else type(root).__name__))
    return WriteFailed(f"could not write {path}: {reason} ({free_space(path)} there)")


def _orbax_leftover(unraisable: Any) -> bool:
    """An exception Python could not raise from what a failed orbax save left behind: a coroutine of its writer
    threads collected after their event loop closed."""
    code = getattr(unraisable.object, "cr_code", None)
    return (code is not None and "orbax" in code.co_filename) or (
        isinstance(unraisable.exc_value, RuntimeError) and str(unraisable.exc_value) == "Event loop is closed")


def _quiet_orbax_leftovers() -> None:
    """From the first save on, what a failed orbax save leaves behind stays quiet: Python's 'Exception ignored in'
    reports of its leftovers (during the save or whenever collected; every other report goes on to the hook
    before) and the error records of its threads (`_OrbaxErrors`). A failed save is reported once, in one line,
    by `save_state`'s caller."""
    previous = sys.unraisablehook
    if not getattr(previous, "drops_orbax_leftovers", False):
        def hook(unraisable: Any) -> None:
            if not _orbax_leftover(unraisable):
                previous(unraisable)

        hook.drops_orbax_leftovers = True
        sys.unraisablehook = hook
        for name in ("absl", "asyncio"):  # a traceback per writer thread; 'Task exception was never retrieved'
            logging.getLogger(name).addFilter(_OrbaxErrors())


class _OrbaxErrors(logging.Filter):
    """Drops the error records of orbax's writer threads (absl's, logged from orbax's files) and asyncio's reports
    of orbax tasks whose exception nobody retrieved: a failed save is reported once, in one line, by the caller."""

    failed = False  # a save has failed in this process: from then on, asyncio's lost exceptions are orbax's

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        from_orbax = "orbax" in record.pathname or "orbax" in message or (
            _OrbaxErrors.failed and record.name == "asyncio" and "exception was never retrieved" in message)
        return not (from_orbax and record.levelno >= logging.ERROR)


def save_state(directory: str, step: int, state: Any, meta: dict) -> None:
    """Part 1 of a checkpoint step: `state` (a pytree of arrays) and `meta` (JSON) as `<directory>/<step>`; the
    step is not complete until `commit`. WriteFailed (one line) when the disk refuses it; what orbax left of the
    step is removed, the steps before it stay as they were."""
    _quiet_orbax_leftovers()
    try:
        with _manager(directory) as manager:
            manager.save(step, args=ocp.args.Composite(state=ocp.args.StandardSave(state),
                                                       meta=ocp.args.JsonSave(meta)), force=True)
            manager.wait_until_finished()
    except Exception as error:  # noqa: BLE001 -- orbax wraps the disk's error in its own kinds
        if jax.process_index() == 0:
            _remove_step_folders(directory, step)
        # What orbax's writer threads leave after a failure, collected now, its reports dropped: their coroutines
        # that will never be awaited included (the run is about to end with one line).
        warnings.filterwarnings("ignore", message=r"coroutine .* was never awaited", category=RuntimeWarning)
        _OrbaxErrors.failed = True
        gc.collect()
        raise write_failed(os.path.join(directory, str(step)), error) from error
    crash_point("state_saved")


def _remove_step_folders(directory: str, step: int) -> None:
    """Step `step`'s folder and orbax's temporary folders for it, gone (renamed away first, so a kill mid-way never
    leaves a half-deleted folder under the step's name)."""
    if not os.path.isdir(directory):
        return
    for name in os.listdir(directory):
        if name == str(step) or name.startswith(f"{step}.orbax-checkpoint-tmp"):
            path = os.path.join(directory, name)
            doomed = os.path.join(directory, f".removing-{name}")
            os.replace(path, doomed)
            shutil.rmtree(doomed, ignore_errors=True)


def commit(directory: str, step: int, files: tuple[str, ...] = ()) -> None:
    """Part 3, on process 0: the record of step `step` (the digest of its state and of each of `files`, paths
    relative to the folder above `directory`), written atomically last; then the records of the steps orbax has
    rotated out are removed."""
    if jax.process_index() != 0:
        return
    run_dir = os.path.dirname(os.path.abspath(directory))
    record = {"state": _tree_digest(os.path.join(directory, str(step))),
              "files": {name: _file_digest(os.path.join(run_dir, name)) for name in files}}
    write_atomic(_digest_path(directory, step), json.dumps(record, indent=1).encode())
    crash_point("committed")
    kept = set(_step_folders(directory))
    for name in os.listdir(directory):
        stem = name.removesuffix(".sha256")
        if stem != name and stem.isdigit() and int(stem) not in kept:
            os.remove(os.path.join(directory, name))


def save(directory: str, step: int, state: Any, meta: dict) -> None:
    """A checkpoint step of `state` alone: `save_state` then `commit`."""
    save_state(directory, step, state, meta)
    commit(directory, step)


def _digest_path(directory: str, step: int) -> str:
    return os.path.join(directory, f"{step}.sha256")


def write_atomic(path: str, data: bytes) -> None:
    """`data` into `path` through a temporary file, flushed to the disk and renamed over it: a reader sees all of
    it or the old file. WriteFailed (one line) when the disk refuses it; the temporary file is removed."""
    try:
        with open(path + ".tmp", "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(path + ".tmp", path)
    except OSError as error:
        if os.path.exists(path + ".tmp"):
            os.remove(path + ".tmp")
        raise write_failed(path, error) from error


def _file_digest(path: str) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def _tree_digest(folder: str) -> str:
    """SHA-256 over every file under `folder`: its relative path and its bytes, in sorted order."""
    digest = hashlib.sha256()
    for root, _, files in sorted(os.walk(folder)):
        for name in sorted(files):
            path = os.path.join(root, name)
            digest.update(os.path.relpath(path, folder).encode() + b"\0")
            with open(path, "rb") as f:
                digest.update(f.read())
    return digest.hexdigest()


def read_record(directory: str, step: int) -> dict | None:
    """Step `step`'s record ({"state": digest, "files": {path: digest}}), or None when it has none (incomplete).
    A record of the runs made before records listed files (a bare digest of the state) reads with no files."""
    path = _digest_path(directory, step)
    if not os.path.exists(path):
        return None
    with open(path) as f:
        text = f.read().strip()
    if re.fullmatch(r"[0-9a-f]{64}", text):
        return {"state": text, "files": {}}
    try:
        record = json.loads(text)
        return {"state": str(record["state"]), "files": dict(record["files"])}
    except (ValueError, KeyError, TypeError):
        raise ValueError(f"{path} cannot be read as a checkpoint's record (damaged)") from None


def _step_folders(directory: str) -> list[int]:
    """The steps with a folder in `directory` (complete or not), oldest first."""
    if not os.path.isdir(directory):
        return []
    return sorted(int(name) for name in os.listdir(directory)
                  if name.isdigit() and os.path.isdir(os.path.join(directory, name)))


def complete_steps(directory: str) -> list[int]:
    """The steps of `directory` with their record written (what `commit` ends), oldest first; not yet verified."""
    return [step for step in _step_folders(directory) if os.path.exists(_digest_path(directory, step))]


def incomplete_steps(directory: str) -> list[int]:
    """The steps with a folder but no record: a crash came before their `commit`."""
    complete = set(complete_steps(directory))
    return [step for step in _step_folders(directory) if step not in complete]


def verify(directory: str, step: int) -> None:
    """ValueError unless checkpoint `step` has its record and matches it: a step without one is unverified
    (incomplete, or written before records) and is refused, never restored on trust."""
    record = read_record(directory, step)
    if record is None:
        raise ValueError(f"checkpoint {directory}/{step} has no digest (incomplete: the run stopped while writing "
                         "it), so it cannot be verified")
    if _tree_digest(os.path.join(directory, str(step))) != record["state"]:
        raise ValueError(f"checkpoint {directory}/{step} does not match its digest (corrupt or changed)")


def files_intact(directory: str, step: int) -> bool:
    """Every file step `step`'s record lists exists and matches its digest."""
    record = read_record(directory, step)
    run_dir = os.path.dirname(os.path.abspath(directory))
    return record is not None and all(os.path.isfile(os.path.join(run_dir, name))
                                      and _file_digest(os.path.join(run_dir, name)) == digest
                                      for name, digest in record["files"].items())


def _params_files(run_dir: str, step: int) -> list[str]:
    """Step `step`'s params files (with their digests) in either params folder of `run_dir`."""
    names = [os.path.join(folder, f"{step}.msgpack{suffix}") for folder in (PARAMS_FOLDER, AVERAGE_FOLDER)
             for suffix in ("", ".sha256")]
    return [name for name in names if os.path.exists(os.path.join(run_dir, name))]


def _params_steps_of(run_dir: str) -> set[int]:
    return {step for folder in (PARAMS_FOLDER, AVERAGE_FOLDER) for step in params_steps(os.path.join(run_dir, folder))}


def tidy(directory: str) -> list[str]:
    """Before a resume trains (process 0): every incomplete step of `directory` removed (its state folder,
    orbax's temporary folders, and the params files written for it: a step without a record never happened and
    training writes it again), records without a state folder and the temporary files of writes cut short
    removed. Returns a line per step removed."""
    run_dir = os.path.dirname(os.path.abspath(directory))
    removed = []
    complete = complete_steps(directory)
    newest = complete[-1] if complete else -1
    for step in incomplete_steps(directory):
        _remove_step_folders(directory, step)
        removed.append(f"step {step} (its state was written but not its record)")
    for name in os.listdir(directory) if os.path.isdir(directory) else []:
        stem = name.removesuffix(".sha256")
        if name.startswith(".removing-") or ".orbax-checkpoint-tmp" in name:
            shutil.rmtree(os.path.join(directory, name), ignore_errors=True)
        elif stem != name and stem.isdigit() and not os.path.isdir(os.path.join(directory, stem)):
            os.remove(os.path.join(directory, name))
    for folder in (run_dir, directory, *(os.path.join(run_dir, f) for f in (PARAMS_FOLDER, AVERAGE_FOLDER))):
        for name in os.listdir(folder) if os.path.isdir(folder) else []:
            if name.endswith(".tmp") and os.path.isfile(os.path.join(folder, name)):  # a write_atomic cut short
                os.remove(os.path.join(folder, name))
    for step in sorted(_params_steps_of(run_dir)):
        if step > newest:  # params written for a step whose record never came
            for name in _params_files(run_dir, step):
                os.remove(os.path.join(run_dir, name))
            if not any(line.startswith(f"step {step} ") for line in removed):
                removed.append(f"step {step} (its params file was written but not the checkpoint's record)")
    return removed


def set_aside(directory: str, step: int, aside: str) -> str:
    """Step `step` (state folder, record, the params files of that step) moved into `<aside>/checkpoint-<step>`,
    kept for inspection and out of the run's way; returns that folder."""
    run_dir = os.path.dirname(os.path.abspath(directory))
    target = os.path.join(aside, f"checkpoint-{step}")
    suffix = 1
    while os.path.exists(target):
        target, suffix = os.path.join(aside, f"checkpoint-{step}-{suffix}"), suffix + 1
    os.makedirs(target)
    for path in (os.path.join(directory, str(step)), _digest_path(directory, step)):
        if os.path.exists(path):
            os.replace(path, os.path.join(target, os.path.basename(path)))
    for name in _params_files(run_dir, step):
        os.makedirs(os.path.join(target, os.path.dirname(name)), exist_ok=True)
        os.replace(os.path.join(run_dir, name), os.path.join(target, name))
    return target


def restore_latest(directory: str, like: Any, aside: str | None = None) -> tuple[int, Any, dict]:
    """(step, state, meta) of the newest intact checkpoint: a complete step that matches its record and restores
    into `like`. A corrupt newer one is skipped with a warning, and with `aside` (a resume) moved there
    (`set_aside`) with the params files of every step after the one restored; ValueError (one line) when no step
    is intact. Incomplete steps are never read."""
    steps = sorted(complete_steps(directory), reverse=True)
    if not steps:
        incomplete = incomplete_steps(directory)
        raise ValueError(f"no complete checkpoint in {directory}" +
                         (f" (step {incomplete[-1]} has no digest: the run stopped while writing it)"
                          if incomplete else ""))
    problems = []
    for step in steps:
        try:
            verify(directory, step)
            state, meta = restore(directory, step, like)
        except Exception as error:  # noqa: BLE001 -- any failure to read a step makes it unusable; say which
            text = str(error).splitlines()[0] if str(error) else type(error).__name__
            if aside is not None:
                text += f", set aside in {set_aside(directory, step, aside)}"
            problems.append(f"step {step}: {text}")
            continue
        if aside is not None:  # what was saved after the step restored belongs to the steps set aside
            run_dir = os.path.dirname(os.path.abspath(directory))
            for later in sorted(s for s in _params_steps_of(run_dir) if s > step):
                set_aside(directory, later, aside)
        if problems:
            warnings.warn(f"skipped corrupt checkpoint(s) in {directory} ({'; '.join(problems)}); using step {step}",
                          stacklevel=2)
        return step, state, meta
    raise ValueError(f"no intact checkpoint in {directory}: {'; '.join(problems)}")


# Where a run's params files lie: the last iterate, and the Polyak average where the run keeps one.
PARAMS_FOLDER, AVERAGE_FOLDER = "params", "params_ema"


def save_params(directory: str, step: int, params: Any, meta: dict, keep: int = 3) -> str:
    """Part 2: `params` (host arrays, any leading seed axis kept) and `meta` (JSON) as
    `<directory>/<step>.msgpack` with its digest, atomically; files older than the newest `keep` are removed
    (0 keeps all). Returns the file's path."""
    os.makedirs(directory, exist_ok=True)
    path = os.path.join(directory, f"{step}.msgpack")
    payload = {"params": serialization.to_state_dict(jax.tree.map(np.asarray, params)), "meta": meta}
    data = serialization.msgpack_serialize(payload)
    write_atomic(path, data)
    crash_point("inside_params")
    write_atomic(path + ".sha256", hashlib.sha256(data).hexdigest().encode())
    for old in params_steps(directory)[:-keep] if keep else []:
        for stale in (f"{old}.msgpack", f"{old}.msgpack.sha256"):
            if os.path.exists(os.path.join(directory, stale)):
                os.remove(os.path.join(directory, stale))
    return path


def params_steps(directory: str) -> list[int]:
    """The steps with a params file in `directory`, oldest first."""
    if not os.path.isdir(directory):
        return []
    return sorted(int(name.removesuffix(".msgpack")) for name in os.listdir(directory)
                  if name.endswith(".msgpack") and name.removesuffix(".msgpack").isdigit())


def load_params(directory: str, step: int) -> tuple[Any, dict]:
    """(params as nested dicts of NumPy arrays, meta) of `save_params`; ValueError when the file does not
    match its digest or cannot be read."""
    path = os.path.join(directory, f"{step}.msgpack")
    if not os.path.isfile(path):
        raise ValueError(f"{path} is missing")
    with open(path, "rb") as f:
        data = f.read()
    if not os.path.exists(path + ".sha256"):
        raise ValueError(f"{path} has no digest ({os.path.basename(path)}.sha256): unverified, not read")
    with open(path + ".sha256") as f:
        if hashlib.sha256(data).hexdigest() != f.read().strip():
            raise ValueError(f"{path} does not match its digest (corrupt or changed)")
    try:
        payload = serialization.msgpack_restore(data)
        return payload["params"], dict(payload["meta"])
    except Exception as error:  # noqa: BLE001 -- msgpack raises several kinds for a damaged file
        raise ValueError(f"{path} cannot be read: {error}") from error


def latest_step(directory: str) -> int | None:
    """The newest complete step of `directory` (one with its record), or None."""
    steps = complete_steps(directory)
    return steps[-1] if steps else None


def restore(directory: str, step: int, like: Any) -> tuple[Any, dict]:
    """Checkpoint `step` restored into the structure, shapes and dtypes of `like`.

    The saved tree is compared with `like` from the checkpoint's metadata first, so a mismatch is
    a clear error before any array is read. Checkpoints written before the Q-network's layers
    were named (flax's automatic names, `PatchConv_i` and `Dense_i`) restore too: the same
    layers, renamed (`rename_legacy_layers`); so do those written before EnvState had `component` (a
    mixture's component index, read only by the per-component metrics), as -1 (no component) wherever an
    EnvState is kept (the envs' states, a replay's final states). Either way each leaf is put on `like`'s sharding.
    """
    saved = _saved_shapes(directory, step)
    wanted = {path_name(path): leaf for path, leaf in jax.tree_util.tree_flatten_with_path(like)[0]}
    added = {name for name in set(wanted) - set(saved) if name.rsplit("/", 1)[-1] == ADDED_LEAF}
    legacy = any("PatchConv_0" in path for path in saved)
    for name in [] if legacy else sorted((set(saved) ^ set(wanted)) - added):
        where = "the checkpoint" if name in saved else "the state to restore into"
        raise ValueError(f"checkpoint {directory} step {step}: leaf {name} is only in {where}")
    with _manager(directory) as manager:
        if added or legacy:
            raw = manager.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore(),
                                                                meta=ocp.args.JsonRestore()))
            return _into(like, rename_legacy_layers(raw["state"]), added), dict(raw["meta"])
        for name, leaf in wanted.items():
            if not jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key) and tuple(saved[name]) != leaf.shape:
                raise ValueError(f"checkpoint {directory} step {step}: leaf {name} has shape {tuple(saved[name])}, "
                                 f"expected {leaf.shape}")
        abstract = jax.tree.map(ocp.utils.to_shape_dtype_struct, like)
        restored = manager.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract),
                                                                 meta=ocp.args.JsonRestore()))
    return restored["state"], dict(restored["meta"])


def _entry(entry: Any) -> Any:
    """A tree path entry's key: a dict key, a dataclass field name or a sequence index."""
    return getattr(entry, "key", getattr(entry, "name", getattr(entry, "idx", entry)))


def path_name(path: tuple) -> str:
    """A tree path as 'field/key/index' (leaves are named so in checkpoints and in jaxplan.training.distributed)."""
    return "/".join(str(_entry(e)) for e in path)


def _saved_shapes(directory: str, step: int) -> dict[str, tuple[int, ...]]:
    """Every saved leaf's path and shape, from the checkpoint's metadata (no array is read)."""
    with ocp.StandardCheckpointer() as checkpointer:
        tree = checkpointer.metadata(os.path.join(os.path.abspath(directory), str(step), "state")).item_metadata
    return {path_name(path): leaf.shape for path, leaf in jax.tree_util.tree_flatten_with_path(tree)[0]}


ADDED_LEAF = "component"
"""The one field a checkpoint may lack: EnvState's mixture component, added after checkpoints were written."""
_LEGACY = re.compile(r"(PatchConv|Dense)_(\d+)$")


def _creation_order(name: str) -> tuple[int, int]:
    """Where flax created a legacy layer: the convolutions first, then the dense layers, each by index."""
    kind, index = _LEGACY.match(name).groups()
    return (0 if kind == "PatchConv" else 1), int(index)


def rename_legacy_layers(tree: Any) -> Any:
    """Every dict of layers named `PatchConv_i` / `Dense_i` renamed to today's names, in creation order.

    Which new names apply is read from the layers: convolutions and a hidden layer then the Q
    head (or value and advantage), or an MLP then the head(s). The parameters are unchanged:
    the convolution kernels were already (kh, kw, cin, cout)."""
    if not isinstance(tree, dict):
        return [rename_legacy_layers(v) for v in tree] if isinstance(tree, list) else tree
    if tree and all(_LEGACY.match(k) for k in tree):
        old = sorted(tree, key=_creation_order)
        convs = sum(k.startswith("PatchConv") for k in old)
        denses = len(old) - convs
        dueling = any(np.shape(leaf)[-1] == 1 for leaf in jax.tree.leaves(tree[old[-2]])) if denses >= 3 else False
        heads = ["value", "advantage"] if dueling else ["q"]
        body = ["hidden"] if convs else [f"mlp_{i}" for i in range(denses - len(heads))]
        new = [f"conv_{i}" for i in range(convs)] + body + heads
        return dict(zip(new, (tree[k] for k in old)))
    return {k: rename_legacy_layers(v) for k, v in tree.items()}


def _into(like: Any, raw: Any, added: set[str] = frozenset()) -> Any:
    """The raw restored tree (dicts and lists) put into `like`'s structure and sharding, dtypes checked; the
    leaves named in `added` (absent from older checkpoints) are -1, which names no mixture component."""
    def placed(value, target):
        return jax.device_put(value, target.sharding) if isinstance(target, jax.Array) else value

    def pick(path, target):
        if path_name(path) in added:
            return placed(np.full(target.shape, -1, target.dtype), target)
        node = raw
        for entry in path:
            node = node[_entry(entry)] if isinstance(node, list) else node[str(_entry(entry))]
        typed_key = jax.dtypes.issubdtype(target.dtype, jax.dtypes.prng_key)
        if typed_key and not jax.dtypes.issubdtype(node.dtype, jax.dtypes.prng_key):
            node = jax.random.wrap_key_data(node)
        if node.shape != target.shape or node.dtype != target.dtype:
            raise ValueError(f"checkpoint leaf {jax.tree_util.keystr(path)}: {node.dtype}{node.shape}, "
                             f"expected {target.dtype}{target.shape}")
        return placed(node, target)

    return jax.tree_util.tree_map_with_path(pick, like)
