"""A learned policy on the image of its tracks: the planners' perception pipeline, drawn for a network."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxplan.evaluation import perception, planners, suite
from jaxplan.world import sensing
from jaxplan.world.registry import make
from studies.sensing import noise_study

MOTION = ("obstacles+outside", "obstacles_motion+outside", "path+goal")


def _episode(env, params, steps: int):
    """States of one episode of the reference follower, from its reset."""
    state = env.reset_env(jax.random.key(3), params)
    step = jax.jit(lambda key, state: env.step_env(key, state, planners.reference_follower(key, state, params),
                                                   params))
    states = [state]
    for t in range(steps):
        states.append(step(jax.random.key(100 + t), states[-1]))
    return states


def test_with_exact_fixes_and_no_filtering_the_image_of_the_tracks_is_the_true_image():
    env, params = make("circle_crossing", channels=MOTION)
    tracker = perception.make_alpha_beta(alpha=1.0, beta=1.0, gate=10.0, confirm_hits=1)
    update = jax.jit(lambda tracks, state: tracker.update(tracks, state, params))
    drawn = jax.jit(lambda state, tracks: perception.drawn_state(state, tracks, tracker.confirm_hits, params))
    observe = jax.jit(lambda state: env.observe(state, params))
    tracks = tracker.init(params.max_obstacles)
    differing, shown = [], []
    for t, state in enumerate(_episode(env, params, 12)):
        tracks = update(tracks, state)
        view = drawn(state, tracks)
        active = np.asarray(state.obstacle_active)
        np.testing.assert_array_equal(np.asarray(view.obstacle_active), active)
        np.testing.assert_allclose(np.asarray(view.obstacle_pos)[active], np.asarray(state.obstacle_pos)[active],
                                   atol=1e-5)
        if t >= 1:  # from the second fix on the track has the velocity, so the previous frame too
            np.testing.assert_allclose(np.asarray(view.obstacle_prev_pos)[active],
                                       np.asarray(state.obstacle_prev_pos)[active], atol=1e-4)
        differing.append(int(np.sum(np.asarray(observe(view)) != np.asarray(observe(state)))))
        empty = observe(state.replace(obstacle_active=jnp.zeros_like(state.obstacle_active)))
        shown.append(int(np.sum(np.asarray(observe(view)) != np.asarray(empty))))
    assert min(shown) > 20  # obstacles are in view, so the comparison has something to compare
    assert max(differing) <= 4, differing  # float rounding can move a disk's edge by a pixel, no more


def test_a_missed_report_stays_in_the_image_of_the_tracks():
    env, params = make("crossing", max_obstacles=1, channels=MOTION)
    base = _episode(env, params, 0)[0]
    tracker = perception.make_alpha_beta(**perception.DEFAULT_GAINS)
    velocity = jnp.asarray([0.0, 0.5])
    start = base.robot_pos + jnp.asarray([0.8, -0.5])
    update = jax.jit(lambda tracks, state: tracker.update(tracks, state, params))
    observe = jax.jit(lambda state: env.observe(state, params))
    tracks = tracker.init(1)
    for t, seen in enumerate([True, True, True, False]):
        state = base.replace(obstacle_pos=(start + velocity * params.dt * t)[None],
                             obstacle_prev_pos=(start + velocity * params.dt * (t - 1))[None],
                             obstacle_active=jnp.ones(1, bool),
                             sensing=base.sensing.replace(missed=jnp.asarray([not seen])))
        tracks = update(tracks, state)
    raw = np.asarray(observe(state))[..., 0]
    tracked = np.asarray(observe(perception.drawn_state(state, tracks, tracker.confirm_hits, params)))
    outside = np.asarray(observe(state.replace(obstacle_active=jnp.zeros(1, bool))))[..., 0]
    assert np.array_equal(raw, outside)  # the detector missed it: the raw image has no obstacle
    assert np.sum(tracked[..., 0] > outside) > 20  # the track coasts, so the network still sees it
    assert np.sum(tracked[..., 1] > outside) > np.sum(tracked[..., 0] > outside)  # swept along its velocity


def test_the_study_adds_a_tracks_column_that_reads_the_truth_at_none():
    """A stand-in learned method (`_stand_in`) through
    `study_scenario` at a noisy level; at "none" a +tracks column reads the truth, as the planners do."""
    levels = list(sensing.LEVELS)
    assert noise_study.levels_through_tracks("stand-in+tracks", levels) == ["low", "medium", "high"]
    assert noise_study.levels_through_tracks("stand-in", levels) == []
    learned = {"stand-in": _stand_in()}
    results, reads = noise_study.study_scenario("stand-in" + noise_study.TRACKS_SUFFIX, learned, "crossing",
                                                ["high"], 4, "validation")
    assert reads == {"high": "80x80x3 image of the tracks"} and results["high"]["episodes"] == 4
    assert noise_study._source("stand-in+tracks", "high", learned)["tracker"] == perception.DEFAULT_GAINS
    assert "tracker" not in noise_study._source("stand-in+tracks", "none", learned)
    assert noise_study._label("stand-in+tracks", learned) == "stand-in+tracks"


def _stand_in():
    """A stand-in learned method: it brakes when its image shows an obstacle near the robot."""
    size = 80

    def make_policy(_, params):
        def policy(keys, images, states):
            near = images[:, size // 2 - 10:size // 2 + 10, size // 2 - 10:size // 2 + 10, 0]
            return jnp.where(jnp.any(near > 0, axis=(1, 2)), 0, 4).astype(jnp.int32)
        return policy

    return suite.Method("stand-in", "80x80x3 image", make_policy, None, {"run_dir": "stand-in"})


def test_tuning_the_learned_tracker_plays_the_studys_episodes_at_every_point():
    from studies.sensing import tune_learned_tracker

    points = tune_learned_tracker.candidate_points()
    assert points[0] == {k: float(v) for k, v in perception.DEFAULT_GAINS.items()}
    assert len({tuple(p.items()) for p in points}) == len(points)  # the defaults are not played twice
    chosen = [points[0], {**points[0], "alpha": 1.0, "beta": 1.0, "confirm_hits": 1.0}]

    def make_policy(_, params):  # acts on how many pixels its tracks light, so other tracks steer it elsewhere
        return lambda keys, images, states: (jnp.sum(images[..., 1] > 0, axis=(1, 2)) % 5).astype(jnp.int32)

    method = suite.Method("stand-in", "80x80x3 image", make_policy, None, {"run_dir": "stand-in"})
    tuned = tune_learned_tracker.evaluate_points(method, chosen, "crossing", "high", 6)
    assert tuned["success"].shape == tuned["deviation"].shape == (2,)
    learned = {"stand-in": method}
    assert not np.array_equal(*tuned["success"]) or not np.array_equal(*tuned["deviation"])  # the gains matter
    for point, success, deviation in zip(chosen, tuned["success"], tuned["deviation"]):
        # two levels in one program, each with its own gains: the high one is the tuning's point
        results, _ = noise_study.study_scenario("stand-in+tracks", learned, "crossing", ["low", "high"], 6,
                                                "validation", {"high": point, "low": chosen[1]})
        assert results["high"]["success_rate"] == pytest.approx(float(success))
        assert results["high"]["deviation_mean_m"] == pytest.approx(float(deviation), abs=1e-5)
        assert noise_study._source("stand-in+tracks", "high", learned, {"high": point})["tracker"] == point
    assert noise_study._source("stand-in+tracks", "low", learned, {"high": chosen[1]})["tracker"] == points[0]


def test_tracker_records_give_the_gains_of_their_level_and_nothing_else(tmp_path):
    def record(name, **fields):
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps({"split": "validation", "level": "high", "method": "run/ensemble",
                                    "chosen": {"alpha": 0.7, "beta": 0.3}, **fields}))
        return str(path)

    high, medium = record("high"), record("medium", level="medium", chosen={"gate": 1.5})
    assert noise_study._tracker_choices([high, medium], ["run/ensemble"]) == {"high": {"alpha": 0.7, "beta": 0.3},
                                                                              "medium": {"gate": 1.5}}
    for paths, says in (([record("test", split="test")], "not a tune_learned_tracker record on validation"),
                        ([record("other", method="run/seed0")], "tuned 'run/seed0', which this study does not play"),
                        ([high, record("again")], "two records for level 'high'")):
        with pytest.raises(ValueError, match=says):
            noise_study._tracker_choices(paths, ["run/ensemble"])


def test_the_learned_trackers_gains_are_checked_before_anything_runs(capsys):
    from studies.sensing import tune_learned_tracker

    assert noise_study.build_parser().parse_args(["--tracker", "alpha=0.7,beta=0.3"]).tracker == {"alpha": 0.7,
                                                                                                   "beta": 0.3}
    for bad, says in (("alpha=2", "alpha must be in (0, 1]"), ("speed=1", "unknown tracker gain 'speed'"),
                      ("beta=fast", "tracker gain beta must be a number")):
        with pytest.raises(SystemExit):
            noise_study.build_parser().parse_args(["--tracker", bad])
        assert says in capsys.readouterr().err
    for argv, says in ((["--policy", "potential_field"], "must be a run folder"),
                       (["--policy", "x", "--level", "none"], "--level must be a noisy level"),
                       (["--policy", "x", "--level", "loud"], "unknown sensing level 'loud'"),
                       (["--policy", "x", "--episodes", "1"], "--episodes must be >= 2")):
        assert tune_learned_tracker.main(argv) == 2
        assert says in capsys.readouterr().err


def test_the_test_looks_tracker_is_the_validation_records_choice():
    # The study's noise-study-ensemble step (studies/sensing/Makefile) reads the learned policy whose tracker tuning
    # had the highest mean success.
    import json
    import pathlib
    import re

    root = pathlib.Path(__file__).resolve().parents[1]
    folder = root / "docs" / "ablations" / "ensemble_tracked_image" / "tracker"
    records = {name: json.loads((folder / f"{name}.json").read_text()) for name in ("ensemble", "chosen")}
    assert all(r["split"] == "validation" and r["level"] == "medium" for r in records.values())
    best = max(records, key=lambda name: records[name]["chosen_mean_success"])
    makefile = (root / "studies" / "sensing" / "Makefile").read_text()
    gains = dict(item.split("=") for item in re.search(r"^LEARNED_TRACKER := (\S+)$", makefile, re.M)[1].split(","))
    assert {k: float(v) for k, v in gains.items()} == records[best]["chosen"]
    assert re.search(rf"\$\(NOISE\) --split test --policy \$\(RERUN\) --seed-index {best} --tracks", makefile)


def test_the_worlds_own_tracker_draws_the_image_the_tracked_image_policy_draws():
    """With `sensing_tracker` 1 the detector runs the tracker itself (`jaxplan.world.tracker`), so a policy can
    train on the image of its tracks: at `medium`, step by step, the same tracks and frames as the evaluation's
    pipeline (`tracked_image`) builds beside a raw world, and the same true episode."""
    noise = sensing.level_overrides("medium")
    gains = dict(tracker_alpha=0.7, tracker_beta=0.3, tracker_gate=1.5, tracker_confirm_hits=2, tracker_max_misses=3)
    env, raw_params = make("circle_crossing", channels=MOTION, **noise)
    _, world_params = make("circle_crossing", channels=MOTION, sensing_tracker=1.0, **gains, **noise)
    tracker = perception.make_alpha_beta(alpha=0.7, beta=0.3, gate=1.5, confirm_hits=2, max_misses=3)

    @jax.jit
    def frames(key):
        raw, world = env.reset_env(key, raw_params), env.reset_env(key, world_params)
        tracks = tracker.update(tracker.init(raw_params.max_obstacles), raw, raw_params)

        def body(carry, t):
            raw, world, tracks = carry
            action = planners.reference_follower(key, raw, raw_params)
            step_key = jax.random.fold_in(key, t)
            raw, world = env.step_env(step_key, raw, action, raw_params), env.step_env(step_key, world, action,
                                                                                       world_params)
            tracks = tracker.update(tracks, raw, raw_params)
            drawn = env.observe(perception.drawn_state(raw, tracks, tracker.confirm_hits, raw_params), raw_params)
            out = (drawn, env.observe(world, world_params), env.observe(raw, raw_params),
                   world.robot_pos - raw.robot_pos, world.sensing.tracks.pos - tracks.pos,
                   world.sensing.tracks.hits - tracks.hits)
            return (raw, world, tracks), out

        return jax.lax.scan(body, (raw, world, tracks), jnp.arange(30))[1]

    drawn, seen, raw_frames, robot_gap, track_gap, hits_gap = jax.vmap(frames)(jax.random.split(jax.random.key(8), 6))
    assert not np.any(np.asarray(robot_gap)) and not np.any(np.asarray(hits_gap))  # one truth, the same tracks
    assert np.abs(np.asarray(track_gap)).max() < 1e-5
    differing = np.sum(np.asarray(drawn) != np.asarray(seen), axis=(2, 3, 4))
    assert differing.max() <= 6, differing.max()  # float rounding can move a disk's edge by a pixel, no more
    assert np.sum(np.asarray(raw_frames) != np.asarray(seen)) > 1000  # and the raw reports draw another image
