"""Replay invariants at every fill level and across wrap-around; eager size checks."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxplan.agents.replay import make_replay_buffer

NUM_ENVS, SLOTS, SEQUENCE = 3, 5, 2


@pytest.fixture(scope="module")
def buffer():
    return make_replay_buffer(NUM_ENVS * SLOTS, NUM_ENVS, batch_size=NUM_ENVS * SLOTS, sequence_length=SEQUENCE)


def _item(step):
    # Each item records when and where it was written; a pytree with two dtypes.
    return {"step": jnp.full(NUM_ENVS, step, jnp.int32), "env": jnp.arange(NUM_ENVS, dtype=jnp.int32),
            "frame": jnp.full((NUM_ENVS, 2, 2), step % 256, jnp.uint8)}


def test_every_fill_level_and_wraparound(buffer):
    add, sample = jax.jit(buffer.add), jax.jit(buffer.sample)
    state = buffer.init(_item(0))
    assert state.items["frame"].dtype == jnp.uint8 and state.items["frame"].shape == (NUM_ENVS, SLOTS, 2, 2)
    assert not buffer.can_sample(state)
    for step in range(3 * SLOTS + 2):
        state = add(state, _item(step))
        added = step + 1
        assert int(state.added) == added
        assert bool(buffer.can_sample(state)) == (added >= SEQUENCE)
        if added < SEQUENCE:
            continue
        batch = sample(state, jax.random.key(step))
        steps, envs = np.asarray(batch["step"]), np.asarray(batch["env"])
        assert steps.shape == (NUM_ENVS * SLOTS, SEQUENCE)
        oldest_kept = max(0, added - SLOTS)
        assert steps.min() >= oldest_kept and steps.max() <= step  # only items still in the buffer
        np.testing.assert_array_equal(np.diff(steps, axis=1), 1)  # consecutive steps...
        assert (envs == envs[:, :1]).all()  # ...of one environment
        np.testing.assert_array_equal(np.asarray(batch["frame"])[:, :, 0, 0], steps % 256)
        # Every window fully in the buffer can be drawn, for every env (300 draws, at most 12 windows).
        draws = [sample(state, jax.random.key(1000 * step + k)) for k in range(20)]
        windows = {(int(e), int(s)) for d in draws for e, s in zip(d["env"][:, 0], d["step"][:, 0])}
        assert windows == {(e, s) for e in range(NUM_ENVS) for s in range(oldest_kept, added - SEQUENCE + 1)}


def test_sizes_are_checked_before_tracing():
    with pytest.raises(ValueError, match="batch_size"):
        make_replay_buffer(100, 4, batch_size=101)
    with pytest.raises(ValueError, match="num_envs"):
        make_replay_buffer(100, 0, batch_size=1)
    with pytest.raises(ValueError, match="multiple of num_envs"):
        make_replay_buffer(10, 4, batch_size=1)
    with pytest.raises(ValueError, match="sequence_length"):
        make_replay_buffer(8, 4, batch_size=1, sequence_length=2)
