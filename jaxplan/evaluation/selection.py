"""Which member of a multi-seed run to play: the one its own validation check ranks first."""

from __future__ import annotations


def mean_over(scenarios: dict, key: str) -> float:
    return sum(r[key] for r in scenarios.values()) / len(scenarios)


def seed_names(evaluation: dict) -> list[str]:
    """An eval.json's members, "seed_0", "seed_1", ..., in index order."""
    return sorted((name for name in evaluation if name.startswith("seed_")), key=lambda n: int(n[5:]))


def chosen_seed(evaluation: dict) -> int:
    """The member with the highest mean validation success over the suite (ties: the smaller mean deviation),
    from the run's own end-of-run check: the choice never reads the test split."""
    def score(name: str) -> tuple[float, float]:
        return (mean_over(evaluation[name], "success_rate"), -mean_over(evaluation[name], "deviation_mean_m"))
    return int(max(seed_names(evaluation), key=score)[5:])
