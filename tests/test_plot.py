"""Training curves are written as readable PNGs."""

import json

import numpy as np
import pytest

from jaxplan.cli import plot

pytest.importorskip("matplotlib")


def test_plot_writes_readable_pngs(tmp_path):
    rows = [{"env_steps": 100 * (i + 1), "seed": seed, "loss": float("nan") if i == 0 else 1.0 / (i + 1),
             "mean_q": 0.1 * i, "episode_return": float(i), "success_rate": i / 10, "collision_rate": 0.1}
            for seed in range(2) for i in range(10)]
    (tmp_path / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    paths = plot.plot_run(str(tmp_path))
    assert [p.rsplit("/", 1)[1] for p in paths] == ["loss.png", "mean_q.png", "curves.png"]
    import matplotlib.image

    for path in paths:
        image = matplotlib.image.imread(path)
        assert image.ndim == 3 and image.shape[0] > 200 and image.shape[1] > 400
        assert np.std(image) > 0.01  # not blank
    assert plot.main([str(tmp_path / "missing")]) == 2


def test_a_mixture_run_gets_one_panel_per_component(tmp_path):
    rows = [{"env_steps": 100 * (i + 1), "seed": 0, "loss": 1.0, "mean_q": 0.0, "episode_return": 0.0,
             "success_rate": 0.5, "collision_rate": 0.1, "success_rate/crossing": i / 10,
             "success_rate/trap": None if i < 3 else 1 - i / 10} for i in range(10)]
    for row in rows[:2]:  # logged before a resume onto code with the per-component columns
        del row["success_rate/crossing"], row["success_rate/trap"]
    (tmp_path / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    paths = plot.plot_run(str(tmp_path))
    assert paths[-1].endswith("scenarios.png")
    import matplotlib.image

    image = matplotlib.image.imread(paths[-1])
    assert image.shape[1] > 2 * image.shape[0] and np.std(image) > 0.01  # two panels side by side, not blank
