"""Compiled programs kept on disk between processes, so that a resume, a second run of a config and the
end-of-run check load their programs instead of compiling them again.

On a CPU, compiling the training chunk and its init is more than half of the time a first `pqn` run
takes to reach 95% success on crossing (studies/learner_speed, step 8). A program is found by
the SHA-256 of its lowered text (StableHLO) together with everything else that shapes the machine code:
the jax and jaxlib versions, the backend and its devices, `XLA_FLAGS`, and the host CPU's model and
instruction-set flags (code compiled for one CPU may not run on another that shares a home folder).

Each entry is written to a temporary file, flushed, renamed over its name and read back; it carries
the SHA-256 of its payload, checked on every load. An entry that fails the check, or that this jax
cannot load, is removed and the program compiled again: a damaged cache costs a compile, never a
wrong program or a failed run. A cache that cannot be written (a full or read-only disk) is passed
over in silence for the same reason. The folder holds at most `MAX_BYTES`; the entries least
recently used go first.

The folder is `$JAXPLAN_PROGRAM_CACHE` when set ("off" turns the cache off), else
`$XDG_CACHE_HOME/jaxplan/programs` (`~/.cache/jaxplan/programs`). Where JAX's own persistent
compilation cache is on (`JAX_COMPILATION_CACHE_DIR`) this one stands aside: JAX's cache then keeps
the programs (without this module's checks), and an executable it loaded cannot be serialised whole.
Entries are pickles, as JAX's own compilation cache is: keep the folder as private as your code.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import platform
import tempfile
import time
from typing import Any

import jax

ENV = "JAXPLAN_PROGRAM_CACHE"
MAX_BYTES = 2 << 30
MAGIC = b"jaxplan-program-1\n"
SUFFIX = ".program"


def folder() -> str | None:
    """Where programs are kept, or None when the cache is off: turned off, a run over several processes, or
    JAX's persistent compilation cache in use instead (`JAX_COMPILATION_CACHE_DIR`)."""
    where = os.environ.get(ENV)
    if where is not None and where.strip().lower() in ("", "off", "0", "false", "no"):
        return None
    if jax.process_count() > 1:  # each process holds part of a program compiled for every device
        return None
    if jax.config.jax_compilation_cache_dir and jax.config.jax_enable_compilation_cache:
        return None  # JAX's own cache is on: an executable it loaded serialises without its code
    if where is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        where = os.path.join(base, "jaxplan", "programs")
    return where


def _host() -> str:
    """The CPU's model and instruction-set flags (Linux), or what Python knows of it elsewhere."""
    try:
        with open("/proc/cpuinfo") as f:
            lines = [line for line in f if line.startswith(("model name", "flags"))]
        return "".join(sorted(set(lines)))
    except OSError:
        return f"{platform.machine()} {platform.processor()}"


def key(lowered: jax.stages.Lowered) -> str:
    """The hex SHA-256 naming `lowered`'s compiled program on this host."""
    import jaxlib

    digest = hashlib.sha256()
    for part in (lowered.as_text(), jax.__version__, jaxlib.__version__, jax.default_backend(),
                 jax.devices()[0].client.platform_version, repr([(d.id, d.device_kind) for d in jax.devices()]),
                 os.environ.get("XLA_FLAGS", ""), _host()):
        digest.update(part.encode())
        digest.update(b"\0")
    return digest.hexdigest()


def compile(lowered: jax.stages.Lowered) -> Any:
    """`lowered.compile()`, loaded from the cache where this program was compiled before, and kept there
    otherwise."""
    where = folder()
    if where is None:
        return lowered.compile()
    path = os.path.join(where, key(lowered) + SUFFIX)
    loaded = _load(path)
    if loaded is not None:
        return loaded
    compiled = lowered.compile()
    _store(where, path, compiled)
    return compiled


def _load(path: str) -> Any:
    from jax.experimental import serialize_executable

    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError:
        return None
    try:
        payload = _payload(data)
        executable, in_tree, out_tree = pickle.loads(payload)
        compiled = serialize_executable.deserialize_and_load(executable, in_tree, out_tree)
    except Exception:  # damaged, or written by a jax that this one cannot load: compile it again
        _remove(path)
        return None
    try:
        os.utime(path)  # the eviction's "recently used"
    except OSError:
        pass
    return compiled


def _payload(data: bytes) -> bytes:
    """The entry's payload, after checking its magic line and digest (ValueError otherwise)."""
    header = len(MAGIC) + 65
    if len(data) < header or not data.startswith(MAGIC):
        raise ValueError("not a program entry")
    digest, payload = data[len(MAGIC):header - 1].decode(), data[header:]
    if hashlib.sha256(payload).hexdigest() != digest:
        raise ValueError("digest mismatch")
    return payload


def _store(where: str, path: str, compiled: Any) -> None:
    from jax.experimental import serialize_executable

    try:
        payload = pickle.dumps(serialize_executable.serialize(compiled))
    except Exception:  # a program this jax cannot serialise (host callbacks, constants): not cached
        return
    data = MAGIC + hashlib.sha256(payload).hexdigest().encode() + b"\n" + payload
    temporary = None
    try:
        os.makedirs(where, exist_ok=True)
        descriptor, temporary = tempfile.mkstemp(dir=where, prefix=".", suffix=".tmp")
        with os.fdopen(descriptor, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(temporary, path)
        temporary = None
        with open(path, "rb") as f:  # verified: what a later load will read
            _payload(f.read())
        _evict(where)
    except (OSError, ValueError):
        _remove(path)
    finally:
        if temporary is not None:
            _remove(temporary)


def _evict(where: str, max_bytes: int = MAX_BYTES) -> None:
    """Remove the least recently used entries past `max_bytes`, and temporary files older than an hour
    (left by a process killed while it wrote)."""
    entries, now = [], time.time()
    for name in os.listdir(where):
        path = os.path.join(where, name)
        try:
            stat = os.stat(path)
        except OSError:
            continue
        if name.endswith(".tmp") and now - stat.st_mtime > 3600:
            _remove(path)
        elif name.endswith(SUFFIX):
            entries.append((stat.st_mtime, stat.st_size, path))
    total = sum(size for _, size, _ in entries)
    for _, size, path in sorted(entries):
        if total <= max_bytes:
            break
        _remove(path)
        total -= size


def _remove(path: str) -> None:
    try:
        os.remove(path)
    except OSError:
        pass
