"""How two methods compare on a scenario: the difference of their success rates, with a 95% interval, in words.

Methods play the same episodes (episode i of a scenario is the same episode for every policy,
`rollouts`), so the comparison is paired: the interval is Newcombe's square-and-add interval for
the difference of paired proportions (Newcombe 1998, "Improved confidence intervals for the
difference between binomial proportions based on paired data", Statistics in Medicine 17,
2635-2650, method 10): each rate's Wilson interval, combined with the correlation of the two
methods' outcomes over the episodes. Where a record holds only the counts (no per-episode
outcomes), `unpaired` gives the same interval with the correlation taken as zero, which is
Newcombe's hybrid score interval for independent samples; it is wider whenever the methods'
outcomes correlate positively, as they do on shared episodes, and is always labelled as unpaired.

The words are fixed before any figure is read (issue 34): **better** where the interval's lower
end is above 0; **as good** where it is above -MARGIN (a non-inferiority margin of 3 points);
**behind** otherwise. "Behind" includes "too few episodes to tell": two methods that both succeed
in every one of n episodes have a lower end of -z^2 / (n + z^2), below -3 points for n < 125, so
comparisons need at least 125 episodes (the suite plays 200 or 500). The caller must pass
summaries of the same episodes (the same split, root and count); `compare` checks the count only.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from jaxplan.evaluation.rollouts import Z95, wilson_interval

MARGIN = 0.03  # non-inferiority margin: "as good" allows a true difference down to -3 points
WORDS = ("better", "as good", "behind")


class Difference(NamedTuple):
    """`rate - other_rate` and its 95% interval [low, high]; `paired` says whether the outcomes were paired."""

    difference: float
    low: float
    high: float
    episodes: int
    paired: bool

    @property
    def word(self) -> str:
        return verdict(self.low)


def verdict(low: float, margin: float = MARGIN) -> str:
    """The word for a difference whose interval's lower end is `low`."""
    if not (isinstance(low, (int, float)) and math.isfinite(low)):
        raise ValueError(f"low must be a finite number, got {low!r}")
    if low > 0:
        return "better"
    return "as good" if low > -margin else "behind"


def _combine(s1: int, n1: int, s2: int, n2: int, psi: float, z: float) -> tuple[float, float]:
    """Newcombe's square-and-add limits of s1/n1 - s2/n2 from each rate's Wilson interval and the correlation psi."""
    (l1, u1), (l2, u2) = wilson_interval(s1, n1, z), wilson_interval(s2, n2, z)
    p1, p2 = s1 / n1, s2 / n2
    d = p1 - p2
    below = (p1 - l1) ** 2 - 2 * psi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2
    above = (p2 - l2) ** 2 - 2 * psi * (p2 - l2) * (u1 - p1) + (u1 - p1) ** 2
    return max(-1.0, d - math.sqrt(max(below, 0.0))), min(1.0, d + math.sqrt(max(above, 0.0)))


def paired_table(mine: np.ndarray, other: np.ndarray) -> tuple[int, int, int, int]:
    """(both succeed, only mine, only the other, neither) over the same episodes."""
    mine, other = np.asarray(mine, bool), np.asarray(other, bool)
    if mine.ndim != 1 or mine.shape != other.shape or mine.size == 0:
        raise ValueError(f"outcomes must be two equal non-empty 1-D arrays, got shapes {mine.shape} and {other.shape}")
    return (int(np.sum(mine & other)), int(np.sum(mine & ~other)), int(np.sum(~mine & other)),
            int(np.sum(~mine & ~other)))


def paired(mine: np.ndarray, other: np.ndarray, z: float = Z95) -> Difference:
    """The paired difference of success rates, mine minus the other's, over the same episodes (booleans)."""
    both, only_mine, only_other, neither = paired_table(mine, other)
    n = both + only_mine + only_other + neither
    first, second = both + only_mine, both + only_other  # successes of each
    margins = (first, n - first, second, n - second)
    # Newcombe's phi with his continuity correction of the cross-product.
    cross = both * neither - only_mine * only_other
    corrected = cross - n / 2 if cross > n / 2 else (cross if cross < 0 else 0.0)
    psi = 0.0 if min(margins) == 0 else corrected / math.sqrt(math.prod(margins))
    low, high = _combine(first, n, second, n, psi, z)
    return Difference(round((first - second) / n, 6), low, high, n, True)


def unpaired(successes: int, episodes: int, other_successes: int, other_episodes: int,
             z: float = Z95) -> Difference:
    """The difference of two success rates from their counts alone (records without per-episode outcomes)."""
    for name, count, total in (("successes", successes, episodes), ("other_successes", other_successes,
                                                                    other_episodes)):
        if not (isinstance(total, int) and total > 0 and isinstance(count, int) and 0 <= count <= total):
            raise ValueError(f"{name} must be an integer in [0, {total}] with episodes > 0, got {count!r}")
    low, high = _combine(successes, episodes, other_successes, other_episodes, 0.0, z)
    return Difference(round(successes / episodes - other_successes / other_episodes, 6), low, high,
                      min(episodes, other_episodes), False)


def successes_of(outcomes: str) -> np.ndarray:
    """The per-episode success booleans of a summary's `outcomes` (`rollouts.summarise`)."""
    if not isinstance(outcomes, str) or set(outcomes) - set("SCT?"):
        raise ValueError("outcomes must be a string of S, C, T (one letter per episode)")
    return np.frombuffer(outcomes.encode(), np.uint8) == ord("S")


def compare(entry: dict, other: dict) -> Difference:
    """Two methods' entries for one scenario (`rollouts.summarise` dicts): paired where both hold the
    per-episode outcomes of the same episodes, unpaired from the counts otherwise."""
    if "outcomes" in entry and "outcomes" in other:
        for e in (entry, other):
            if len(e["outcomes"]) != e["episodes"]:
                raise ValueError(f"outcomes must hold one letter per episode ({e['episodes']}), got "
                                 f"{len(e['outcomes'])}")
        return paired(successes_of(entry["outcomes"]), successes_of(other["outcomes"]))
    count = lambda e: int(round(e["success_rate"] * e["episodes"]))  # noqa: E731
    return unpaired(count(entry), entry["episodes"], count(other), other["episodes"])


def strictest(entry: dict, others: dict[str, dict]) -> tuple[str, Difference]:
    """`entry` against each of `others` (name: entry of the same scenario): the name and difference of the
    strictest comparison, the one with the lowest lower end (against the best of them, in effect)."""
    return min(((name, compare(entry, other)) for name, other in others.items()), key=lambda pair: pair[1].low)
