"""Paired comparisons over a few runs: a variant against a reference on the same sequences.

Odometry figures of one simulated seed swing by a factor of 2 between configurations that are
equally good on average, so a claim such as "25% less ATE over 6 seeds" needs its uncertainty.
The bootstrap here resamples the *pairs* (one sequence = one pair), so the spread between
sequences, which both variants share, is kept out of the interval.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PairedChange:
    """Relative change of a mean, as fractions (-0.2 = 20% less than the reference)."""

    change: float
    """mean(values) / mean(reference) - 1"""
    low: float
    """lower end of the bootstrap interval"""
    high: float
    """upper end of the bootstrap interval"""
    level: float
    """coverage of [low, high], e.g. 0.9"""


def change_of_means(
    values, reference, level: float = 0.9, resamples: int = 5000, seed: int = 0
) -> PairedChange:
    """Change of the mean of `values` against the mean of `reference`, with a paired bootstrap.

    The interval is the percentile interval of the resampled changes, widened about the change
    by sqrt(N / (N - 1)). With few pairs it is still too narrow: on simulated figures (a 15%
    change, 20% noise per pair) a nominal 90% covered 67% of trials with 3 pairs, 82% with 6,
    86% with 12 and 88% with 24. Read it as the least uncertainty there is.

    Args:
        values, reference: [N] figures of N sequences (values[i] and reference[i] on the same
            sequence), N >= 2, reference positive on average.
        level: coverage of the percentile interval.
        resamples: bootstrap resamples of the N pairs (drawn with replacement).
        seed: of the resampling, so the interval is reproducible.
    Raises:
        ValueError: shapes differ, fewer than 2 pairs, a non-finite figure, level not in (0, 1).
    """
    values = np.asarray(values, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    if values.ndim != 1 or values.shape != reference.shape:
        raise ValueError(f"values and reference must be [N] of one length, got {values.shape} and "
                         f"{reference.shape}")
    if len(values) < 2:
        raise ValueError(f"a paired comparison needs at least 2 pairs, got {len(values)}")
    if not (np.all(np.isfinite(values)) and np.all(np.isfinite(reference))):
        raise ValueError("values and reference must be finite")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    if not reference.mean() > 0:
        raise ValueError(f"the reference's mean must be positive, got {reference.mean()}")
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(values), size=(resamples, len(values)))
    reference_means = reference[picks].mean(axis=1)
    valid = reference_means > 0
    changes = values[picks][valid].mean(axis=1) / reference_means[valid] - 1.0
    change = float(values.mean() / reference.mean() - 1.0)
    tail = 100 * (1 - level) / 2
    low, high = np.percentile(changes, [tail, 100 - tail])
    # A resample's mean spreads by sqrt((n-1)/n) of the sample mean's spread: widen to match.
    widen = np.sqrt(len(values) / (len(values) - 1))
    low, high = change + widen * (low - change), change + widen * (high - change)
    return PairedChange(change, float(low), float(high), level)


def format_change(values, reference, digits: int = 0) -> str:
    """'-20% [-43%, +19%]': the change of the mean in percent (`digits` decimals), with its 90%
    paired interval from 2 pairs on (`change_of_means`); just the change for one pair."""
    values = np.asarray(values, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    if len(values) < 2:
        return f"{100 * (values.mean() / reference.mean() - 1):+.{digits}f}%"
    paired = change_of_means(values, reference)
    return f"{100 * paired.change:+.{digits}f}% [{100 * paired.low:+.0f}%, {100 * paired.high:+.0f}%]"


def format_relative_change(value, reference) -> str:
    """'+1.7%': the change of `value` against `reference` in percent; n/a when either is missing
    (None) or `reference` is 0."""
    if value is None or reference in (None, 0):
        return "n/a"
    return f"{100 * (value - reference) / reference:+.1f}%"


def format_paired_change(results: dict[str, dict[str, dict]], variant: str, key: str,
                         reference: str = "none") -> str:
    """'+1.7% [-20%, +31%]': the change of `variant`'s mean `key` against `reference`'s over the
    sequences of `results` ({sequence: {variant: figures}}) that ran both, with its paired
    interval from 2 pairs on; n/a when a figure is missing or the reference's mean is not positive."""
    paired = [runs for runs in results.values() if variant in runs and reference in runs]
    values = [runs[variant].get(key) for runs in paired]
    references = [runs[reference].get(key) for runs in paired]
    if not values or any(v is None or not np.isfinite(v) for v in [*values, *references]):
        return "n/a"
    if not np.mean(references) > 0:
        return "n/a"
    return format_change(values, references, digits=1)


def chance_pairs(by_seed: dict[str, dict], seeds: list) -> list[tuple[object, dict[str, dict[str, dict]]]]:
    """What the RANSAC seed alone changes: for each of `seeds` after the first, (that seed,
    {sequence: {"first": figures with the first seed, "other": figures with that seed}}) over
    the sequences of `by_seed` ({sequence: {seed: figures}}) that ran both seeds. Compare
    "other" against "first" with `format_relative_change` or `format_paired_change`."""
    if not seeds:
        return []
    first = seeds[0]
    return [(other, {name: {"first": per_seed[first], "other": per_seed[other]}
                     for name, per_seed in by_seed.items() if first in per_seed and other in per_seed})
            for other in seeds[1:]]
