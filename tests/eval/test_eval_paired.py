"""Paired bootstrap of a change of means: exact centre, coverage, and what it refuses."""

import numpy as np
import pytest

from eval.paired import chance_pairs, change_of_means, format_paired_change, format_relative_change


def test_change_is_the_ratio_of_means_and_a_constant_factor_has_no_spread() -> None:
    reference = np.array([0.1, 0.3, 0.2, 0.6])
    result = change_of_means(0.8 * reference, reference)
    assert result.change == pytest.approx(-0.2)
    # Every resample keeps the factor: the sequences' own spread does not widen the interval.
    assert result.low == pytest.approx(-0.2) and result.high == pytest.approx(-0.2)
    assert result.level == 0.9


def test_interval_covers_the_true_change_about_as_often_as_its_level() -> None:
    """Reference figures spread by a factor of 2 between sequences (as simulated seeds do), the
    variant is 15% lower with 20% noise per pair: the 90% interval holds -15% in most trials."""
    rng = np.random.default_rng(1)
    hits, widths = {6: [], 24: []}, {6: [], 24: []}
    truth = 0.85 * np.exp(0.02) - 1  # E[exp(0.2 z)] = exp(0.02)
    for trial in range(400):
        n = 6 if trial % 2 else 24
        reference = rng.uniform(0.05, 0.4, n)
        values = 0.85 * reference * np.exp(0.2 * rng.standard_normal(n))
        result = change_of_means(values, reference, resamples=1000, seed=trial)
        hits[n].append(result.low <= truth <= result.high)
        widths[n].append(result.high - result.low)
    # A bootstrap over few pairs under-covers (about 82% with 6, 88% with 24; see its docstring).
    assert 0.72 <= np.mean(hits[6]) <= 0.95 and 0.8 <= np.mean(hits[24]) <= 0.97
    assert np.median(widths[24]) < 0.6 * np.median(widths[6])  # 4x the pairs: about half as wide


def test_is_reproducible_from_its_seed() -> None:
    values, reference = [0.1, 0.4, 0.2], [0.2, 0.3, 0.25]
    assert change_of_means(values, reference, seed=3) == change_of_means(values, reference, seed=3)


@pytest.mark.parametrize(
    ("values", "reference", "kwargs", "message"),
    [
        ([0.1, 0.2], [0.1, 0.2, 0.3], {}, "one length"),
        ([0.1], [0.2], {}, "at least 2 pairs"),
        ([0.1, float("nan")], [0.1, 0.2], {}, "finite"),
        ([0.1, 0.2], [0.1, 0.2], {"level": 1.0}, "level"),
        ([0.1, 0.2], [0.0, 0.0], {}, "positive"),
    ],
)
def test_refuses_what_it_cannot_compare(values, reference, kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        change_of_means(values, reference, **kwargs)


def test_format_change_gives_the_interval_from_two_pairs_on() -> None:
    from eval.paired import format_change

    assert format_change([0.8, 1.6], [1.0, 2.0]) == "-20% [-20%, -20%]"
    assert format_change([0.5], [1.0], digits=1) == "-50.0%"


def test_relative_change_in_percent_and_n_a_without_a_reference() -> None:
    assert format_relative_change(1.5, 1.0) == "+50.0%" and format_relative_change(0.5, 1.0) == "-50.0%"
    assert format_relative_change(None, 1.0) == format_relative_change(1.0, 0) == "n/a"


def test_chance_pairs_pair_each_other_seed_with_the_first_on_the_sequences_that_ran_both() -> None:
    by_seed = {"a": {0: {"ate": 1.0}, 1: {"ate": 2.0}}, "b": {0: {"ate": 3.0}}}
    [(seed, pairs)] = chance_pairs(by_seed, [0, 1])
    assert seed == 1 and pairs == {"a": {"first": {"ate": 1.0}, "other": {"ate": 2.0}}}
    assert format_paired_change(pairs, "other", "ate", "first") == "+100.0%"  # one pair: no interval
    assert chance_pairs(by_seed, [0]) == []
