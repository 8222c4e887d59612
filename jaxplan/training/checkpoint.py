"""Atomic checkpoints of a whole TrainState with orbax-checkpoint.

orbax writes each step into a temporary folder and renames it when complete, so a run
killed mid-save leaves the previous checkpoint intact. It writes sharded arrays as the global
arrays they are (every process its own shards), and restores into whatever sharding `like`
has: a run saved on 4 devices resumes on 1 (`jaxplan.training.distributed`). Nothing is pickled.

Each checkpoint is followed by a digest of its files (`<step>.sha256`, SHA-256 over every file's
path and bytes), written after it; `restore_latest` checks it and falls back to the newest intact
checkpoint when the latest is corrupt. Beside each checkpoint `save_params` writes the Q-network's
parameters alone (`params/<step>.msgpack` in the run folder, flax's msgpack of plain dicts of
arrays, with its own digest; a few MB against the TrainState's replay and optimiser): what
evaluation, export and a robot need. Parameter names are the same for every conv implementation
and dtype, so either artifact loads into any of them.
"""

from __future__ import annotations

import hashlib
import os
import re
import warnings
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp
from flax import serialization


def _manager(directory: str, keep: int = 3) -> ocp.CheckpointManager:
    options = ocp.CheckpointManagerOptions(max_to_keep=keep, enable_async_checkpointing=False)
    return ocp.CheckpointManager(os.path.abspath(directory), options=options, item_names=("state", "meta"))


def save(directory: str, step: int, state: Any, meta: dict) -> None:
    """Write `state` (a pytree of arrays) and `meta` (JSON) as checkpoint `step`, then its digest."""
    with _manager(directory) as manager:
        manager.save(step, args=ocp.args.Composite(state=ocp.args.StandardSave(state),
                                                   meta=ocp.args.JsonSave(meta)), force=True)
        manager.wait_until_finished()
        kept = set(manager.all_steps())
    if jax.process_index() == 0:
        write_atomic(_digest_path(directory, step), _tree_digest(os.path.join(directory, str(step))).encode())
        for name in os.listdir(directory):  # digests of the checkpoints orbax has rotated out
            stem = name.removesuffix(".sha256")
            if stem != name and stem.isdigit() and int(stem) not in kept:
                os.remove(os.path.join(directory, name))


def _digest_path(directory: str, step: int) -> str:
    return os.path.join(directory, f"{step}.sha256")


def write_atomic(path: str, data: bytes) -> None:
    """`data` into `path` through a temporary file renamed over it: a reader sees all of it or the old file."""
    with open(path + ".tmp", "wb") as f:
        f.write(data)
    os.replace(path + ".tmp", path)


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


def verify(directory: str, step: int) -> None:
    """ValueError unless checkpoint `step` matches the digest written after it. A checkpoint without a
    digest (runs made before digests, or a kill between the two writes) passes unverified here; its
    restore still has to succeed."""
    path = _digest_path(directory, step)
    if not os.path.exists(path):
        return
    with open(path) as f:
        expected = f.read().strip()
    if _tree_digest(os.path.join(directory, str(step))) != expected:
        raise ValueError(f"checkpoint {directory}/{step} does not match its digest (corrupt or changed)")


def restore_latest(directory: str, like: Any) -> tuple[int, Any, dict]:
    """(step, state, meta) of the newest intact checkpoint: one that matches its digest and restores into
    `like`. A corrupt newer one is skipped with a warning; ValueError (one line) when none is intact."""
    with _manager(directory) as manager:
        steps = sorted(manager.all_steps(), reverse=True)
    if not steps:
        raise ValueError(f"no checkpoint in {directory}")
    problems = []
    for step in steps:
        try:
            verify(directory, step)
            state, meta = restore(directory, step, like)
        except Exception as error:  # noqa: BLE001 -- any failure to read a step makes it unusable; say which
            problems.append(f"step {step}: {str(error).splitlines()[0] if str(error) else type(error).__name__}")
            continue
        if problems:
            warnings.warn(f"skipped corrupt checkpoint(s) in {directory} ({'; '.join(problems)}); using step {step}",
                          stacklevel=2)
        return step, state, meta
    raise ValueError(f"no intact checkpoint in {directory}: {'; '.join(problems)}")


# Where a run's params files lie: the last iterate, and the Polyak average where the run keeps one.
PARAMS_FOLDER, AVERAGE_FOLDER = "params", "params_ema"


def save_params(directory: str, step: int, params: Any, meta: dict, keep: int = 3) -> str:
    """Write `params` (host arrays, any leading seed axis kept) and `meta` (JSON) as
    `<directory>/<step>.msgpack`, atomically; files older than the newest `keep` are removed (0 keeps all)."""
    os.makedirs(directory, exist_ok=True)
    path = os.path.join(directory, f"{step}.msgpack")
    payload = {"params": serialization.to_state_dict(jax.tree.map(np.asarray, params)), "meta": meta}
    data = serialization.msgpack_serialize(payload)
    write_atomic(path, data)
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
    with open(path, "rb") as f:
        data = f.read()
    if os.path.exists(path + ".sha256"):
        with open(path + ".sha256") as f:
            if hashlib.sha256(data).hexdigest() != f.read().strip():
                raise ValueError(f"{path} does not match its digest (corrupt or changed)")
    try:
        payload = serialization.msgpack_restore(data)
        return payload["params"], dict(payload["meta"])
    except Exception as error:  # noqa: BLE001 -- msgpack raises several kinds for a damaged file
        raise ValueError(f"{path} cannot be read: {error}") from error


def latest_step(directory: str) -> int | None:
    if not os.path.isdir(directory):
        return None
    with _manager(directory) as manager:
        return manager.latest_step()


def restore(directory: str, step: int, like: Any) -> tuple[Any, dict]:
    """Checkpoint `step` restored into the structure, shapes and dtypes of `like`.

    The saved tree is compared with `like` from the checkpoint's metadata first, so a mismatch is
    a clear error before any array is read. Checkpoints written before the Q-network's layers
    were named (flax's automatic names, `PatchConv_i` and `Dense_i`) restore too: the same
    layers, renamed (`rename_legacy_layers`).
    """
    saved = _saved_shapes(directory, step)
    with _manager(directory) as manager:
        if any("PatchConv_0" in path for path in saved):
            raw = manager.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore(),
                                                                meta=ocp.args.JsonRestore()))
            return _into(like, rename_legacy_layers(raw["state"])), dict(raw["meta"])
        wanted = {path_name(path): leaf for path, leaf in jax.tree_util.tree_flatten_with_path(like)[0]}
        for name in sorted(set(saved) ^ set(wanted)):
            where = "the checkpoint" if name in saved else "the state to restore into"
            raise ValueError(f"checkpoint {directory} step {step}: leaf {name} is only in {where}")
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


def _into(like: Any, raw: Any) -> Any:
    """The raw restored tree (dicts and lists) put into `like`'s structure, dtypes checked."""
    def pick(path, target):
        node = raw
        for entry in path:
            node = node[_entry(entry)] if isinstance(node, list) else node[str(_entry(entry))]
        typed_key = jax.dtypes.issubdtype(target.dtype, jax.dtypes.prng_key)
        if typed_key and not jax.dtypes.issubdtype(node.dtype, jax.dtypes.prng_key):
            node = jax.random.wrap_key_data(node)
        if node.shape != target.shape or node.dtype != target.dtype:
            raise ValueError(f"checkpoint leaf {jax.tree_util.keystr(path)}: {node.dtype}{node.shape}, "
                             f"expected {target.dtype}{target.shape}")
        return node

    return jax.tree_util.tree_map_with_path(pick, like)
