"""The paired comparison's interval against published answers, and its words on both sides of every edge."""

import numpy as np
import pytest

from jaxplan.evaluation import comparison


def _pairs(both, only_mine, only_other, neither):
    """Per-episode successes of two methods with the given paired 2x2 table."""
    mine = [True] * (both + only_mine) + [False] * (only_other + neither)
    other = [True] * both + [False] * only_mine + [True] * only_other + [False] * neither
    return np.array(mine), np.array(other)


@pytest.mark.parametrize("table, expected", [
    # Cavo et al. (2012) in Fagerland, Lydersen and Laake, "Statistical Analysis of Contingency Tables" (2017),
    # chapter 8: Newcombe's square-and-add interval -0.0621 (-0.1186 to -0.0046), as their R package
    # contingencytables prints it in its own tests.
    ((59, 6, 16, 80), (-0.0621, -0.1186, -0.0046)),
    # Bentur et al. (2009), the same chapter's other example: -0.2857 (-0.5069 to -0.0256).
    ((1, 1, 7, 12), (-0.2857, -0.5069, -0.0256)),
])
def test_the_paired_interval_equals_the_published_one(table, expected):
    result = comparison.paired(*_pairs(*table))
    assert result.paired and result.episodes == sum(table)
    assert (round(result.difference, 4), round(result.low, 4), round(result.high, 4)) == expected


@pytest.mark.parametrize("counts, expected", [
    # Newcombe (1998), "Interval estimation for the difference between independent proportions: comparison of
    # eleven methods", Statistics in Medicine 17, 873-890, Table II, method 10 (the hybrid score interval).
    ((56, 70, 48, 80), (0.0524, 0.3339)),
    ((9, 10, 3, 10), (0.1705, 0.8090)),
    ((5, 56, 0, 29), (-0.0381, 0.1926)),
    ((0, 10, 0, 20), (-0.1611, 0.2775)),
    ((10, 10, 0, 20), (0.6791, 1.0)),
])
def test_the_unpaired_interval_equals_the_published_one(counts, expected):
    result = comparison.unpaired(*counts)
    assert not result.paired and (round(result.low, 4), round(result.high, 4)) == expected


def test_perfect_methods_need_enough_episodes_to_be_as_good():
    # Both succeed everywhere: no correlation can be estimated (a margin is 0) and the interval is the
    # independent one, whose lower end -z^2 / (n + z^2) clears the 3-point margin from 125 episodes on.
    for n, word in ((124, "behind"), (125, "as good"), (200, "as good")):
        every = np.ones(n, bool)
        result = comparison.paired(every, every)
        assert result.word == word and result.low == pytest.approx(-1.959964**2 / (n + 1.959964**2))


def test_swapping_the_methods_mirrors_the_interval():
    mine, other = _pairs(59, 6, 16, 80)
    forward, backward = comparison.paired(mine, other), comparison.paired(other, mine)
    assert forward.difference == -backward.difference
    assert forward.low == pytest.approx(-backward.high) and forward.high == pytest.approx(-backward.low)


def test_pairing_narrows_the_interval_where_outcomes_agree():
    # Six episodes only mine wins, none only the planner's: paired, the lower end clears 0; from the counts alone
    # (as if the episodes were independent) it does not.
    paired = comparison.paired(*_pairs(180, 6, 0, 14))
    unpaired = comparison.unpaired(186, 200, 180, 200)
    assert paired.difference == unpaired.difference
    assert paired.word == "better" and unpaired.word == "as good"
    assert unpaired.low < paired.low and not unpaired.paired


@pytest.mark.parametrize("table, word", [
    ((180, 5, 0, 15), "as good"),  # the lower end just below 0 (-0.08 points)
    ((180, 6, 0, 14), "better"),  # just above (+0.30)
    ((189, 0, 1, 10), "as good"),  # one episode behind: the lower end at -2.77 points
    ((188, 0, 2, 10), "behind"),  # two: -3.53, past the 3-point margin
])
def test_each_word_on_both_sides_of_its_edge_on_real_tables(table, word):
    assert comparison.paired(*_pairs(*table)).word == word


@pytest.mark.parametrize("low, word", [(1e-9, "better"), (0.0, "as good"), (-0.0299, "as good"),
                                       (-0.03, "behind"), (-0.5, "behind")])
def test_the_words_at_their_edges(low, word):
    assert comparison.verdict(low) == word


def test_equal_methods_on_200_episodes_are_as_good_but_not_better():
    same = np.arange(200) < 190
    result = comparison.paired(same, same)
    assert result.difference == 0 and result.word == "as good" and result.low < 0 < result.high


def test_compare_pairs_summaries_with_outcomes_and_falls_back_to_counts():
    mine = {"success_rate": 0.93, "episodes": 200, "outcomes": "S" * 186 + "C" * 14}
    other = {"success_rate": 0.9, "episodes": 200, "outcomes": "S" * 180 + "T" * 20}
    assert comparison.compare(mine, other) == comparison.paired(np.arange(200) < 186, np.arange(200) < 180)
    bare = {k: v for k, v in mine.items() if k != "outcomes"}
    assert comparison.compare(bare, other) == comparison.unpaired(186, 200, 180, 200)


@pytest.mark.parametrize("call, field", [
    (lambda: comparison.paired(np.ones(3, bool), np.ones(4, bool)), "outcomes"),
    (lambda: comparison.paired(np.ones(0, bool), np.ones(0, bool)), "outcomes"),
    (lambda: comparison.unpaired(5, 4, 1, 4), "successes"),
    (lambda: comparison.unpaired(1, 4, 1, 0), "other_successes"),
    (lambda: comparison.successes_of("SSX"), "outcomes"),
    (lambda: comparison.compare({"outcomes": "SS", "episodes": 3, "success_rate": 1.0},
                                {"outcomes": "SS", "episodes": 2, "success_rate": 1.0}), "outcomes"),
    (lambda: comparison.verdict(float("nan")), "low"),
])
def test_bad_input_is_one_line_naming_the_field(call, field):
    with pytest.raises(ValueError) as error:
        call()
    assert str(error.value).startswith(field) and "\n" not in str(error.value)


def test_a_summary_records_each_episode_outcome_in_order():
    from jaxplan.evaluation.rollouts import EpisodeStats, summarise

    n = 4
    flags = lambda *v: np.array(v, bool)  # noqa: E731
    stats = EpisodeStats(success=flags(1, 0, 0, 1), collision=flags(0, 1, 0, 0), timeout=flags(0, 0, 1, 0),
                         length=np.full(n, 10), episode_return=np.zeros(n), deviation_mean=np.zeros(n),
                         deviation_rms=np.zeros(n), deviation_max=np.zeros(n), path_length=np.ones(n),
                         reference_length=np.ones(n), min_clearance=np.ones(n), intrusion_steps=np.zeros(n, int))
    summary = summarise(stats, 0.1)
    assert summary["outcomes"] == "SCTS"
    assert comparison.successes_of(summary["outcomes"]).tolist() == [True, False, False, True]


def test_the_strictest_comparison_is_the_one_with_the_lowest_lower_end():
    def entry(n):
        return {"success_rate": n / 200, "episodes": 200, "outcomes": "S" * n + "C" * (200 - n)}

    name, difference = comparison.strictest(entry(190), {"weak": entry(150), "strong": entry(196), "even": entry(190)})
    assert name == "strong" and difference == comparison.compare(entry(190), entry(196))
