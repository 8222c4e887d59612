"""The training mixture of every registered scenario, and the head-on grid's delayed ball."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxplan
from jaxplan.world import scenarios


def test_mixture_draws_every_component_with_its_own_params():
    env, params = jaxplan.make("mixture")
    states = jax.jit(jax.vmap(env.reset_env, in_axes=(0, None)))(jax.random.split(jax.random.key(0), 400), params)
    counts = np.bincount(np.asarray(states.obstacle_active.sum(-1)), minlength=scenarios.TRAP_DISKS + 1)
    # crossing, crossing-angle and overtaking place 1 ball; circle, random and clutter 6; the trap and
    # trap_escape 19.
    assert set(np.flatnonzero(counts)) == {1, 6, scenarios.TRAP_DISKS}
    assert counts[1] / 400 == pytest.approx(3 / 8, abs=0.08) and counts[19] / 400 == pytest.approx(2 / 8, abs=0.07)
    # Each component keeps its own traced params: the overtaking leader's 0.2-0.4 m/s, the others' 0.4-1.
    speeds = np.linalg.norm(np.asarray(states.obstacle_vel), axis=-1)[np.asarray(states.obstacle_active)]
    assert np.all(speeds < 1.0 + 1e-5) and np.any((speeds > 0) & (speeds < 0.4))


def test_the_state_names_the_component_that_drew_it():
    env, params = jaxplan.make("mixture")
    states = jax.jit(jax.vmap(env.reset_env, in_axes=(0, None)))(jax.random.split(jax.random.key(1), 400), params)
    component = np.asarray(states.component)
    assert set(component) == set(range(len(env.components)))
    # Each index is the component whose ball count the state has (env.components: crossing, crossing_angle,
    # overtaking with 1; circle_crossing, random, clutter with 6; trap and trap_escape with 19).
    balls = {"crossing": 1, "crossing_angle": 1, "overtaking": 1, "circle_crossing": 6, "random": 6, "clutter": 6,
             "trap": scenarios.TRAP_DISKS, "trap_escape": scenarios.TRAP_DISKS}
    expected = np.asarray([balls[env.components[i]] for i in component])
    np.testing.assert_array_equal(np.asarray(states.obstacle_active.sum(-1)), expected)
    # The trap starts at its fixed start, trap_escape anywhere short of the U: they differ in the robot's start.
    starts = np.asarray(states.robot_pos)
    trap, escape = starts[component == env.components.index("trap")], starts[component == 7]
    assert np.ptp(trap, 0).max() < np.ptp(escape, 0).max()
    # Outside a mixture the index is 0, and a step keeps it until the reset.
    single, single_params = jaxplan.make("trap")
    assert single.components == () and int(single.reset_env(jax.random.key(0), single_params).component) == 0
    # A step reports the component of the episode it ended, while the state it resets to names its own; within an
    # episode the index stays. With one step an episode, every step ends one.
    short = params.replace(max_steps=1)
    changed = 0
    for i in range(6):
        state = jax.tree.map(lambda x, i=i: x[i], states)
        _, after, _, terminated, truncated, info = env.step(jax.random.key(10 + i), state, 0, short)
        assert bool(terminated | truncated) and int(info["component"]) == int(state.component)
        assert int(after.component) == int(env.reset_for_step(jax.random.key(10 + i), short).component)
        changed += int(after.component) != int(state.component)
    assert changed  # some resets drew another component: the two indices were told apart
    _, kept, *_, info = env.step(jax.random.key(2), jax.tree.map(lambda x: x[3], states), 0, params)
    assert int(kept.time) == 1 and int(kept.component) == int(info["component"]) == int(component[3])


def _draws(keys, params, reset):
    return jax.jit(jax.vmap(reset, in_axes=(0, None)))(keys, params)


def _same_draws(a, b):
    """Two mixtures' resets drew the same episodes: every integer and boolean leaf (components, which disks are
    active, counters) equal, every float leaf equal to a few ulps. Bit for bit at XLA's default optimisation; the
    suite's cheapest code generation (conftest) orders some float ops of the two programs differently."""
    def raw(leaf):
        return np.asarray(jax.random.key_data(leaf) if jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key) else leaf)

    for x, y in zip(map(raw, jax.tree.leaves(a)), map(raw, jax.tree.leaves(b))):
        if np.issubdtype(x.dtype, np.floating):
            np.testing.assert_allclose(x, y, rtol=4e-7, atol=1e-6)
        else:
            np.testing.assert_array_equal(x, y)


def test_the_trap_weight_draws_the_trap_more_often_and_changes_nothing_at_one():
    env, params = jaxplan.make("mixture")
    reset = jax.jit(jax.vmap(env.reset_env, in_axes=(0, None)))
    keys = jax.random.split(jax.random.key(0), 2000)
    trap_share = lambda p: float(np.mean(np.asarray(reset(keys, p).obstacle_active.sum(-1)) == scenarios.TRAP_DISKS))  # noqa: E731
    # Weight 3 for trap and trap_escape against 1 for the six others: 6 / 12 of the draws.
    assert trap_share(params.replace(mixture_trap_weight=3.0)) == pytest.approx(0.5, abs=0.035)
    assert trap_share(params.replace(mixture_trap_weight=0.0)) == 0.0
    # At 1 every draw is the unweighted mixture's, the one every earlier run trained on.
    unflagged = scenarios.mixture([(scenarios.crossing, {}), (scenarios.trap, {"num_obstacles": scenarios.TRAP_DISKS})])
    flagged = scenarios.mixture([(scenarios.crossing, {}), (scenarios.trap, {"num_obstacles": scenarios.TRAP_DISKS})],
                                trap=[False, True])
    _same_draws(_draws(keys, params, unflagged), _draws(keys, params, flagged))


def test_the_crowd_weight_draws_circle_crossing_and_random_more_often_and_changes_nothing_at_one():
    env, params = jaxplan.make("mixture")
    reset = jax.jit(jax.vmap(env.reset_env, in_axes=(0, None)))
    keys = jax.random.split(jax.random.key(0), 2000)
    crowd = [env.components.index(name) for name in ("circle_crossing", "random")]
    share = lambda p: float(np.mean(np.isin(np.asarray(reset(keys, p).component), crowd)))  # noqa: E731
    # Weight 3 for circle_crossing and random against 1 for the six others: 6 / 12 of the draws; with the trap's
    # weight at 3 as well, 6 / 16.
    assert share(params.replace(mixture_crowd_weight=3.0)) == pytest.approx(0.5, abs=0.035)
    assert share(params.replace(mixture_crowd_weight=3.0, mixture_trap_weight=3.0)) == pytest.approx(6 / 16, abs=0.035)
    assert share(params.replace(mixture_crowd_weight=0.0)) == 0.0
    unflagged = scenarios.mixture([(scenarios.crossing, {}), (scenarios.random_movers, {"num_obstacles": 6})])
    flagged = scenarios.mixture([(scenarios.crossing, {}), (scenarios.random_movers, {"num_obstacles": 6})],
                                crowd=[False, True])
    _same_draws(_draws(keys, params, unflagged), _draws(keys, params, flagged))
    with pytest.raises(ValueError, match="EnvParams.mixture_crowd_weight"):
        jaxplan.make("mixture", mixture_crowd_weight=-1.0)


def test_mixture_rejects_static_overrides_and_bad_weights():
    with pytest.raises(ValueError, match="static EnvParams field"):
        scenarios.mixture([(scenarios.crossing, {"image_size": 40})])
    with pytest.raises(ValueError, match="weights"):
        scenarios.mixture([(scenarios.crossing, {})], weights=[-1.0])
    with pytest.raises(ValueError, match="trap flags"):
        scenarios.mixture([(scenarios.crossing, {})], trap=[True, False])
    with pytest.raises(ValueError, match="EnvParams.mixture_trap_weight"):
        jaxplan.make("mixture", mixture_trap_weight=-1.0)


@pytest.mark.parametrize("speed, delay", [(1.0, 3.0), (0.4, 2.0)])
def test_delayed_ball_is_where_a_waiting_ball_would_be(speed, delay):
    _, params = jaxplan.make("head_on_exact")
    state = scenarios.head_on_delayed(params, speed, delay)
    waiting_at = scenarios.head_on_delayed(params, speed, 0.0).obstacle_pos[0]
    # Unclipped (inside the arena), and at the head-on point exactly `delay` s after the start.
    assert float(jnp.max(state.obstacle_pos[0])) < params.arena_width - state.obstacle_radius[0]
    np.testing.assert_allclose(state.obstacle_pos[0] + state.obstacle_vel[0] * delay, waiting_at, atol=1e-5)
    np.testing.assert_allclose(jnp.linalg.norm(state.obstacle_vel[0]), speed, rtol=1e-6)


def test_trap_escape_starts_anywhere_clear_with_the_traps_reference():
    env, params = jaxplan.make("trap_escape")
    _, trap_params = jaxplan.make("trap")
    keys = jax.random.split(jax.random.key(1), 500)
    states = jax.jit(jax.vmap(env.reset_env, in_axes=(0, None)))(keys, params)
    trap_keys = jax.vmap(lambda k: jax.random.split(k, 3)[0])(keys)  # the key trap_escape hands the trap
    traps = jax.jit(jax.vmap(scenarios.trap, in_axes=(0, None)))(trap_keys, trap_params)
    np.testing.assert_array_equal(states.path, traps.path)  # same U, same reference, other starts
    np.testing.assert_array_equal(states.obstacle_pos, traps.obstacle_pos)
    gap = jnp.linalg.norm(states.obstacle_pos - states.robot_pos[:, None], axis=-1) - states.obstacle_radius
    assert float(gap.min()) > params.robot_radius + scenarios.START_CLEARANCE - 1e-5
    start, goal = states.path[:, 0], states.goal
    unit = (goal - start) / jnp.linalg.norm(goal - start, axis=-1, keepdims=True)
    offset = states.robot_pos - start
    across = jnp.abs(offset[:, 0] * unit[:, 1] - offset[:, 1] * unit[:, 0])
    assert float(jnp.mean(across > 2.0)) > 0.2  # many start beside the U's arms (half-width 1.65 m)
