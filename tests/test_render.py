"""The span rasteriser against a brute-force per-pixel renderer, and pixels placed by hand."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxplan
from jaxplan import EnvParams, new_state

PARAMS = EnvParams(max_obstacles=3)
render = jax.jit(jaxplan.egocentric_image, static_argnums=1)


def brute_force(state, params):
    """Each pixel's centre tested against every shape, in float64 numpy."""
    size, pixel = params.image_size, params.pixel_size
    offsets = (np.arange(size) - (size - 1) / 2) * pixel
    robot = np.asarray(state.robot_pos, np.float64)
    x = robot[0] + offsets[None, :]
    y = robot[1] - offsets[:, None]
    points = np.stack(np.broadcast_arrays(x, y), -1)

    def disks(centres, radii, active):
        hit = np.zeros((size, size), bool)
        for centre, radius, on in zip(np.asarray(centres), np.asarray(radii), np.asarray(active)):
            hit |= on & (np.linalg.norm(points - centre, axis=-1) <= radius)
        return hit

    def capsule(a, b, half_width):
        ab = b - a
        t = np.clip(((points - a) @ ab) / max(ab @ ab, 1e-12), 0, 1)
        return np.linalg.norm(points - (a + t[..., None] * ab), axis=-1) <= half_width

    def path():
        poly = np.asarray(state.path, np.float64)
        return np.any([capsule(a, b, params.path_width_px * pixel / 2) for a, b in zip(poly[:-1], poly[1:])], 0)

    def motion():
        # Each active obstacle swept from where it is to motion_steps of its last displacement ahead.
        pos, prev = np.asarray(state.obstacle_pos, np.float64), np.asarray(state.obstacle_prev_pos, np.float64)
        sweeps = [on & capsule(p, p + params.motion_steps * (p - q), r) for p, q, r, on in
                  zip(pos, prev, np.asarray(state.obstacle_radius), np.asarray(state.obstacle_active))]
        return np.any(sweeps, 0)

    layers = {
        "obstacles": disks(state.obstacle_pos, state.obstacle_radius, state.obstacle_active),
        "obstacles_prev": disks(state.obstacle_prev_pos, state.obstacle_radius, state.obstacle_active),
        "obstacles_motion": motion(),
        "goal": disks(np.asarray(state.goal)[None], [params.goal_radius], [True]),
        "path": path(),
        "outside": (x < 0) | (x > params.arena_width) | (y < 0) | (y > params.arena_height),
    }
    return np.stack([np.any([layers[n] for n in spec.split("+")], 0) for spec in params.channels], -1) * 255


def random_state(key, params):
    keys = jax.random.split(key, 6)
    n = params.max_obstacles
    robot = jax.random.uniform(keys[0], (2,), minval=0.5, maxval=9.5)
    path = jax.random.uniform(keys[1], (4, 2), minval=-1.0, maxval=11.0)
    state = new_state(params, robot, path[-1], jax.random.uniform(keys[2], (n, 2), minval=0.0, maxval=10.0),
                      jnp.zeros((n, 2)), jax.random.uniform(keys[3], (n,), minval=0.05, maxval=1.5),
                      jax.random.bernoulli(keys[4], 0.7, (n,)), path=path)
    prev = state.obstacle_pos + jax.random.normal(keys[5], (n, 2)) * 0.3
    return state.replace(obstacle_prev_pos=prev)


@pytest.mark.parametrize("seed", range(12))
def test_matches_brute_force(seed):
    params = PARAMS if seed % 2 else PARAMS.replace(image_size=45, pixel_size=0.23, path_width_px=3.0,
                                                     motion_steps=float(seed % 3) * 2.5,
                                                     channels=("obstacles", "obstacles_prev", "path", "goal",
                                                               "outside", "obstacles+path+goal",
                                                               "obstacles_motion"))
    state = random_state(jax.random.key(seed), params)
    image = np.asarray(render(state, params))
    expected = brute_force(state, params)
    assert image.dtype == np.uint8 and image.shape == expected.shape
    # float32 against float64: only pixels whose centre is within a hair of an edge may differ.
    assert np.mean(image != expected) < 2e-3, np.argwhere(image != expected)[:10]


def test_pixels_by_hand():
    # Robot at (5, 5): column c shows x = 1.05 + 0.1 c, row r shows y = 8.95 - 0.1 r.
    state = new_state(PARAMS, jnp.array([5.0, 5.0]), jnp.array([9.0, 9.0]),
                      jnp.array([[6.05, 5.05], [0.0, 0.0], [0.0, 0.0]]), jnp.zeros((3, 2)),
                      jnp.array([0.12, 0.5, 0.5]), jnp.array([True, False, False]))
    image = np.asarray(render(state, PARAMS))
    obstacles = image[..., 0]
    # The disk of radius 0.12 at (6.05, 5.05) covers (50, 39) and its 4 neighbours.
    assert obstacles[39, 50] == 255
    assert {tuple(p) for p in np.argwhere(obstacles[30:50, 40:60] == 255) + (30, 40)} == {
        (39, 50), (38, 50), (40, 50), (39, 49), (39, 51)}
    # The arena is 10 m wide and the window 8 m: no outside pixel for a robot in the middle.
    assert obstacles.sum() == 5 * 255
    # The path from (5, 5) to (9, 9) leaves the image's centre toward its top-right corner.
    path = image[..., 2]
    assert path[0, 79] == 255 and path[79, 0] == 0 and path[39, 40] == 255


def test_outside_the_arena():
    state = new_state(PARAMS, jnp.array([1.0, 1.0]), jnp.array([9.0, 9.0]), jnp.zeros((3, 2)), jnp.zeros((3, 2)),
                      jnp.ones(3), jnp.zeros(3, bool))
    image = np.asarray(render(state, PARAMS))[..., 0]
    # x < 0 for columns c < 29.5 (x = -2.95 + 0.1 c); y < 0 for rows r > 49.5.
    assert (image[:, :29] == 255).all() and (image[50:, :] == 255).all()
    assert (image[:50, 30:] == 0).all()


def test_polyline_runs_equal_the_capsules_of_consecutive_points():
    """Each point's disk computed once gives the capsules' intervals to the bit, repeated tail points included."""
    from jaxplan.world import render as raster

    for seed in range(4):
        points = jax.random.uniform(jax.random.key(seed), (8, 2), minval=0.0, maxval=10.0)
        points = points.at[5:].set(points[4])  # padded as new_state pads a short path
        row_y = jnp.linspace(-1.0, 11.0, 80)
        by_pairs = jax.jit(raster.capsule_runs)(points[:-1], points[1:], jnp.float32(0.2), row_y)
        shared = jax.jit(raster.polyline_runs)(points, jnp.float32(0.2), row_y)
        for a, b in zip(shared, by_pairs):
            np.testing.assert_array_equal(a, b)
