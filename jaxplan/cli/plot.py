"""`jaxplan plot RUN_DIR` (`python -m jaxplan.plot`): a run's training curves as PNGs.

Writes loss.png (figure 2), mean_q.png (figure 3, average max-Q of the sampled batches)
and curves.png (loss, Q, episode return, success and collision rates) into RUN_DIR; for a
mixture, scenarios.png too (each component's training success rate, one panel each).
Needs matplotlib (`pip install jaxplan[plot]`).
"""

from __future__ import annotations

import json
import os
import sys

from jaxplan.cli.common import OneLineParser

PANELS = (("loss", "TD loss"), ("mean_q", "average max Q"), ("episode_return", "episode return"),
          ("success_rate", "success rate (training)"), ("collision_rate", "collision rate (training)"))


def load_rows(run_dir: str) -> list[dict]:
    with open(os.path.join(run_dir, "metrics.jsonl")) as f:
        return [json.loads(line) for line in f if line.strip()]


def plot_run(run_dir: str) -> list[str]:
    """Write the PNGs; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    thousands = FuncFormatter(lambda x, _: f"{x / 1000:g}k")
    rows = load_rows(run_dir)
    seeds = sorted({r["seed"] for r in rows})

    def series(name):
        for seed in seeds:
            # None: no update (or episode) yet; NaN: older runs' rows for the same
            mine = [r for r in rows if r["seed"] == seed and r.get(name) is not None and r[name] == r[name]]
            yield seed, [r["env_steps"] for r in mine], [r[name] for r in mine]

    written = []
    for name, title in PANELS[:2]:
        fig, ax = plt.subplots(figsize=(5, 3.2))
        for seed, x, y in series(name):
            ax.plot(x, y, label=f"seed {seed}")
        ax.set(xlabel="environment steps", ylabel=title, title=title)
        ax.xaxis.set_major_formatter(thousands)
        ax.grid(alpha=0.3)
        if len(seeds) > 1:
            ax.legend()
        fig.tight_layout()
        path = os.path.join(run_dir, f"{name}.png")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4 * len(PANELS), 3.2))
    for ax, (name, title) in zip(axes, PANELS):
        for seed, x, y in series(name):
            ax.plot(x, y, label=f"seed {seed}")
        ax.set(xlabel="environment steps", title=title)
        ax.xaxis.set_major_formatter(thousands)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = os.path.join(run_dir, "curves.png")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    written.append(path)
    # Every row's columns: a run resumed from code older than the per-component metrics gains them midway.
    components = list(dict.fromkeys(k.split("/", 1)[1] for r in rows for k in r if k.startswith("success_rate/")))
    if components:
        fig, axes = plt.subplots(1, len(components), figsize=(3.2 * len(components), 3.0), sharey=True,
                                 squeeze=False)
        axes = axes[0]
        for ax, component in zip(axes, components):
            for seed, x, y in series(f"success_rate/{component}"):
                ax.plot(x, y, label=f"seed {seed}")
            ax.set(xlabel="environment steps", title=component, ylim=(-0.02, 1.02))
            ax.xaxis.set_major_formatter(thousands)
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("success rate (training)")
        if len(seeds) > 1:
            axes[-1].legend()
        fig.tight_layout()
        path = os.path.join(run_dir, "scenarios.png")
        fig.savefig(path, dpi=90)
        plt.close(fig)
        written.append(path)
    return written


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="jaxplan plot", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", help="a training run's folder (its metrics.jsonl)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not os.path.exists(os.path.join(args.run_dir, "metrics.jsonl")):
        sys.stderr.write(f"error: no metrics.jsonl in {args.run_dir}\n")
        return 2
    for path in plot_run(args.run_dir):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
