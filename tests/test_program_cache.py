"""The on-disk cache of compiled programs: a second compile loads, a damaged entry is compiled again,
the key follows what shapes the machine code, and a cache that cannot be written costs nothing.

This suite runs with JAX's own persistent cache on (conftest), and the program cache stands aside
while it is; the checks that compile therefore run in a fresh process without it."""

import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp

from jaxplan.training import program_cache

CHILD = textwrap.dedent("""
    import os, sys
    import jax, jax.numpy as jnp, numpy as np
    from jaxplan.training import program_cache

    X = np.linspace(-1.0, 1.0, 128, dtype=np.float32).reshape(16, 8)
    lowered = lambda: jax.jit(lambda x: jnp.tanh(x * 2.0) @ x.T).lower(jnp.ones((16, 8)))
    expected = np.asarray(lowered().compile()(X))
    folder = program_cache.folder()
    entries = lambda: sorted(n for n in os.listdir(folder) if n.endswith(program_cache.SUFFIX))
    compiles = []
    original = jax.stages.Lowered.compile
    jax.stages.Lowered.compile = lambda self, *a, **k: compiles.append(1) or original(self, *a, **k)
    check = lambda compiled: np.testing.assert_array_equal(np.asarray(compiled(X)), expected)
    mode = sys.argv[1]
    if mode == "roundtrip":
        check(program_cache.compile(lowered()))
        assert len(compiles) == 1 and len(entries()) == 1
        second = program_cache.compile(lowered())  # traced and lowered anew, as in another process
        check(second)
        assert len(compiles) == 1, "compiled although the cache holds the program"
        assert second.memory_analysis() is not None  # the memory check reads it before a run starts
    elif mode == "damage":
        for damage in ("flipped byte", "truncated", "empty", "foreign file"):
            for name in entries() if os.path.isdir(folder) else []:
                os.remove(os.path.join(folder, name))
            compiles.clear()
            program_cache.compile(lowered())
            path = os.path.join(folder, entries()[0])
            data = open(path, "rb").read()
            middle = len(data) // 2  # inside the executable: only the digest tells
            damaged = {"flipped byte": data[:middle] + bytes([data[middle] ^ 0xFF]) + data[middle + 1:],
                       "truncated": data[:len(data) // 2], "empty": b"",
                       "foreign file": b"not a program at all" * 10}[damage]
            open(path, "wb").write(damaged)
            check(program_cache.compile(lowered()))
            assert len(compiles) == 2, f"{damage}: the damaged entry was not compiled again"
            check(program_cache.compile(lowered()))
            assert len(compiles) == 2, f"{damage}: the entry was not written whole again"
    elif mode == "unwritable":
        check(program_cache.compile(lowered()))
        check(program_cache.compile(lowered()))
        assert len(compiles) == 2
    print("ok")
""")


def _child(mode: str, folder) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_COMPILATION_CACHE")}
    env.update({program_cache.ENV: str(folder), "JAX_ENABLE_COMPILATION_CACHE": "false"})
    result = subprocess.run([sys.executable, "-c", CHILD, mode], env=env, capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr[-3000:]


def test_a_second_compile_loads_the_first_ones_program(tmp_path):
    _child("roundtrip", tmp_path / "programs")


def test_a_damaged_entry_is_compiled_again_and_rewritten(tmp_path):
    """A flipped byte inside the executable, a truncated file, an empty one, a foreign one: in one process."""
    _child("damage", tmp_path / "programs")


def test_an_unwritable_cache_still_compiles(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("the cache folder's name is taken by a file")
    _child("unwritable", blocker / "programs")
    assert blocker.read_text().startswith("the cache folder")


def _lowered(scale: float = 2.0):
    return jax.jit(lambda x: jnp.tanh(x * scale) @ x.T).lower(jnp.ones((16, 8)))


def test_the_key_follows_the_program_and_the_compiler_flags(monkeypatch):
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    base = program_cache.key(_lowered())
    assert program_cache.key(_lowered()) == base
    assert program_cache.key(_lowered(scale=3.0)) != base
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=true")
    assert program_cache.key(_lowered()) != base


def test_the_folder_is_off_when_asked_and_while_jaxs_own_cache_is_on(tmp_path, monkeypatch):
    monkeypatch.setenv(program_cache.ENV, str(tmp_path))
    assert jax.config.jax_compilation_cache_dir  # this suite's harness turns JAX's cache on
    assert program_cache.folder() is None
    previous = jax.config.jax_enable_compilation_cache
    try:
        jax.config.update("jax_enable_compilation_cache", False)
        assert program_cache.folder() == str(tmp_path)
        for off in ("off", "0", ""):
            monkeypatch.setenv(program_cache.ENV, off)
            assert program_cache.folder() is None
        monkeypatch.delenv(program_cache.ENV)
        monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
        assert program_cache.folder() == str(tmp_path / "xdg" / "jaxplan" / "programs")
    finally:
        jax.config.update("jax_enable_compilation_cache", previous)


def test_eviction_keeps_the_most_recently_used_and_drops_stale_temporaries(tmp_path):
    now = 1_900_000_000
    for age, name in ((300, "a"), (200, "b"), (100, "c")):
        path = tmp_path / (name + program_cache.SUFFIX)
        path.write_bytes(b"x" * 1000)
        os.utime(path, (now - age, now - age))
    stale, fresh = tmp_path / ".old.tmp", tmp_path / ".writing.tmp"
    stale.write_bytes(b"x")
    fresh.write_bytes(b"x")
    os.utime(stale, (0, 0))
    program_cache._evict(str(tmp_path), max_bytes=2000)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.endswith(program_cache.SUFFIX)) == \
        ["b" + program_cache.SUFFIX, "c" + program_cache.SUFFIX]
    assert not stale.exists() and fresh.exists()  # a temporary younger than an hour may still be being written
