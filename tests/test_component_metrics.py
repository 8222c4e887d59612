"""Per-component training curves of a mixture: the tallies by info["component"] and the rows and CSV they make."""

import io

import jax.numpy as jnp
import numpy as np

from jaxplan.agents import common
from jaxplan.training import metrics


def test_tallies_sum_the_ended_episodes_of_each_component():
    # Five envs; envs 0, 2 and 3 end this step (2 by truncation), in components 1, 1 and 2; env 4 runs on.
    done_by = dict(terminated=jnp.array([True, False, True, False, False]),
                   truncated=jnp.array([False, False, False, True, False]))
    info = {"success": jnp.array([True, False, False, False, True]), "collision": jnp.array([False, False, True,
                                                                                              False, False]),
            "component": jnp.array([1, 0, 1, 2, 2], jnp.int32)}
    episode_return = jnp.array([5.0, 1.0, -2.0, 3.0, 7.0])
    tallies, _, _ = common.episode_tallies(episode_return, jnp.zeros(5, jnp.int32), jnp.ones(5), **done_by,
                                           info=info, components=3)
    # Returns after this step's reward of 1: 6, -1 (component 1), 4 (component 2).
    np.testing.assert_array_equal(tallies["component_episodes"], [0, 2, 1])
    np.testing.assert_array_equal(tallies["component_successes"], [0, 1, 0])
    np.testing.assert_allclose(tallies["component_return_sum"], [0.0, 5.0, 4.0])
    assert int(tallies["episodes"]) == 3 and int(tallies["successes"]) == 1
    plain, _, _ = common.episode_tallies(episode_return, jnp.zeros(5, jnp.int32), jnp.ones(5), **done_by, info=info)
    assert not any(name.startswith("component") for name in plain)


def _chunk(per_iteration_components):
    """One seed's chunk of two iterations, with the common metrics the rows need."""
    iterations = len(per_iteration_components)
    episodes = np.array([[sum(c[0]) for c in per_iteration_components]])
    return {
        "episodes": episodes, "return_sum": np.zeros((1, iterations)), "length_sum": np.zeros((1, iterations)),
        "successes": np.array([[sum(c[1]) for c in per_iteration_components]]),
        "collisions": np.zeros((1, iterations)), "timeouts": np.zeros((1, iterations)),
        "epsilon": np.full((1, iterations), 0.5), "loss": np.zeros((1, iterations)),
        "mean_q": np.zeros((1, iterations)), "updated": np.ones((1, iterations), bool),
        "component_episodes": np.array([[c[0] for c in per_iteration_components]]),
        "component_successes": np.array([[c[1] for c in per_iteration_components]]),
        "component_return_sum": np.array([[c[2] for c in per_iteration_components]], float),
    }


def test_rows_give_each_component_its_rate_and_mean_return_and_none_where_nothing_ended():
    # (episodes, successes, return sums) per component, for two iterations of the chunk.
    chunk = _chunk([([2, 0, 1], [1, 0, 1], [4.0, 0.0, 9.0]), ([2, 0, 0], [2, 0, 0], [6.0, 0.0, 0.0])])
    row, = metrics.chunk_rows(chunk, 64, 1.0, 64.0, np.array([3]), components=("a", "b", "c"))
    assert row["episodes/a"] == 4 and row["success_rate/a"] == 0.75 and row["episode_return/a"] == 2.5
    assert row["episodes/b"] == 0 and row["success_rate/b"] is None and row["episode_return/b"] is None
    assert row["success_rate/c"] == 1.0 and row["episode_return/c"] == 9.0
    # The components' episodes add up to the row's, their successes to its rate.
    assert sum(row[f"episodes/{n}"] for n in "abc") == row["episodes"] == 5
    assert row["success_rate"] == sum(row[f"success_rate/{n}"] * row[f"episodes/{n}"] for n in "ac") / 5


def test_the_csv_keeps_the_common_columns_first_and_takes_columns_a_resumed_run_gains():
    chunk = _chunk([([1, 1], [1, 0], [2.0, -1.0])])
    new, = metrics.chunk_rows(chunk, 32, 1.0, 32.0, np.array([1]), components=("a", "b"))
    old = {k: v for k, v in new.items() if "/" not in k}  # a row logged before the per-component columns
    text = io.StringIO()
    metrics._csv(text, [old, new])
    header = text.getvalue().splitlines()[0].split(",")
    assert header[:len(metrics.METRIC_FIELDS)] == list(metrics.METRIC_FIELDS)
    assert header[len(metrics.METRIC_FIELDS):] == ["episodes/a", "success_rate/a", "episode_return/a",
                                                    "episodes/b", "success_rate/b", "episode_return/b"]
