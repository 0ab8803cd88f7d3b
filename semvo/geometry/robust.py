"""Shared robust-estimation machinery: RANSAC options and loop, Huber-weighted Levenberg-Marquardt.

The estimators (essential, rotation-only, absolute pose) plug their minimal solver and their
angular error into :func:`ransac`, and their residual / Jacobian into :func:`robust_least_squares`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class RansacOptions:
    """Settings shared by every RANSAC estimator in :mod:`semvo.geometry`."""

    threshold_deg: float = 0.5
    """Inlier threshold on the estimator's angular error, degrees."""
    confidence: float = 0.999
    """Stop once an all-inlier sample has been drawn with this probability (adaptive stopping)."""
    max_iterations: int = 1000
    """Upper bound on the number of minimal samples drawn."""

    def __post_init__(self) -> None:
        if not 0.0 < self.threshold_deg < 90.0:
            raise ValueError(f"threshold_deg must be in (0, 90), got {self.threshold_deg}")
        if not 0.0 < self.confidence < 1.0:
            raise ValueError(f"confidence must be in (0, 1), got {self.confidence}")
        if self.max_iterations < 1:
            raise ValueError(f"max_iterations must be >= 1, got {self.max_iterations}")


_LATER_BATCH_FACTOR = 4

HUBER_KNEE_PER_MEDIAN = 3.0
"""Huber knee of the final refinements, in units of the median inlier error (see ``huber_knee_deg``)."""

DEFAULT_RANSAC_OPTIONS = RansacOptions()
"""The defaults, as one immutable instance (usable as a default argument)."""


def required_iterations(inlier_ratio: float, sample_size: int, confidence: float) -> int:
    """Number of samples after which an all-inlier sample was drawn with probability ``confidence``."""
    all_inlier = float(np.clip(inlier_ratio, 0.0, 1.0)) ** sample_size
    if all_inlier >= 1.0 - 1e-12:
        return 1
    if all_inlier <= 1e-12:
        return np.iinfo(np.int64).max
    return int(np.ceil(np.log(1.0 - confidence) / np.log(1.0 - all_inlier)))


def ransac(
    num_points: int,
    sample_size: int,
    hypothesize: Callable[[np.ndarray], np.ndarray],
    squared_errors: Callable[[np.ndarray], np.ndarray],
    threshold_sq: float,
    options: RansacOptions,
    rng: np.random.Generator,
    batch_size: int,
    initial_models: np.ndarray | None = None,
) -> tuple[Any, np.ndarray, int]:
    """MSAC with adaptive stopping, drawing minimal samples in vectorised batches.

    The first batch has ``batch_size`` samples, later ones up to ``_LATER_BATCH_FACTOR`` times as many.

    ``hypothesize(indices [K, sample_size]) -> models [M, ...]`` (any number of models, possibly 0);
    ``squared_errors(models [M, ...]) -> [M, num_points]``, compared with ``threshold_sq``.
    ``initial_models`` (e.g. a motion-model prediction) are scored before any sample is drawn.
    Models are ranked by the truncated quadratic cost ``sum_i min(e_i^2, threshold_sq)``.
    Returns ``(best model or None, inlier mask [num_points], number of samples drawn)``.
    """
    best_model = None
    best_cost = np.inf
    best_inliers = np.zeros(num_points, dtype=bool)
    required = options.max_iterations

    def consider(models: np.ndarray) -> None:
        nonlocal best_model, best_cost, best_inliers, required
        if len(models) == 0:
            return
        errors_sq = squared_errors(models)
        costs = np.minimum(errors_sq, threshold_sq).sum(axis=1)
        costs[~np.isfinite(costs)] = np.inf
        best = int(np.argmin(costs))
        if costs[best] < best_cost:
            best_model, best_cost = models[best], costs[best]
            best_inliers = errors_sq[best] < threshold_sq
            ratio = best_inliers.sum() / num_points
            required = min(required, required_iterations(ratio, sample_size, options.confidence))

    if initial_models is not None:
        consider(initial_models)
    iterations = 0
    while iterations < required:
        # later batches may be larger: once a model is known, the remaining count is a good estimate
        largest = batch_size if iterations == 0 else _LATER_BATCH_FACTOR * batch_size
        count = min(largest, required - iterations)
        draws = rng.random((count, num_points))
        samples = np.argpartition(draws, sample_size - 1, axis=1)[:, :sample_size]
        iterations += count
        consider(hypothesize(samples))
    return best_model, best_inliers, iterations


def huber_knee_deg(errors_sq: np.ndarray, threshold_deg: float) -> float:
    """Huber knee, degrees, matched to the noise of a model's inliers.

    ``errors_sq [N]``: squared small-angle errors of the inliers (sine or chord, radians). The knee is
    ``HUBER_KNEE_PER_MEDIAN`` times their median, kept within [1%, 100%] of ``threshold_deg``: inliers
    keep full weight while outliers that slipped under the threshold lose most of their pull.
    """
    median_sq = float(np.median(errors_sq)) if len(errors_sq) else np.nan
    # a chord/sine error may round to a tiny negative; no finite median: the threshold itself
    median_deg = np.degrees(np.sqrt(max(median_sq, 0.0))) if np.isfinite(median_sq) else threshold_deg
    return float(np.clip(HUBER_KNEE_PER_MEDIAN * median_deg, 0.01 * threshold_deg, threshold_deg))


def huber_weights(norms: np.ndarray, delta: float) -> np.ndarray:
    """IRLS weights of the Huber loss for residual norms ``[N]``: 1 inside ``delta``, ``delta/|r|`` beyond."""
    if delta <= 0.0:
        return np.where(norms <= delta, 1.0, delta / np.maximum(norms, 1e-300))
    return delta / np.maximum(norms, delta)


def huber_cost(norms: np.ndarray, delta: float) -> float:
    """Total Huber loss ``sum rho(|r_i|)`` with ``rho(s) = s^2/2`` inside ``delta``, linear beyond."""
    # min(s, delta) * (s - min(s, delta) / 2) is both branches of rho in two array operations
    clipped = np.minimum(norms, delta)
    return float(np.dot(clipped, norms - 0.5 * clipped))


def _row_norms(residuals: np.ndarray) -> np.ndarray:
    """Euclidean norm of each row of ``[N, k]``."""
    return np.sqrt(np.einsum("nk,nk->n", residuals, residuals))


def robust_least_squares(
    residuals_and_jacobian: Callable[[Any], tuple[np.ndarray, np.ndarray]],
    retract: Callable[[Any, np.ndarray], Any],
    state: Any,
    huber_delta: float,
    max_iterations: int = 10,
    step_tolerance: float = 1e-9,
    cost_tolerance: float = 1e-6,
) -> Any:
    """Levenberg-Marquardt with Huber IRLS weights on a manifold.

    ``residuals_and_jacobian(state) -> (r [N, k], J [N, k, P])``: one k-vector residual per
    correspondence (the Huber loss acts on its norm) and its Jacobian with respect to a tangent step.
    ``retract(state, step [P]) -> state``. Stops after ``max_iterations``, at a step shorter than
    ``step_tolerance`` or when an accepted step lowers the robust cost by less than ``cost_tolerance``
    (relative; IRLS converges linearly, so its tail is not worth the time). Returns the state of
    lowest robust cost found.
    """
    residuals, jacobian = residuals_and_jacobian(state)
    norms = _row_norms(residuals)
    cost = huber_cost(norms, huber_delta)
    damping = 1e-4
    num_params = jacobian.shape[2]
    for _ in range(max_iterations):
        flat_jacobian = jacobian.reshape(-1, num_params)
        # weights per correspondence, repeated over its k residual rows
        weights = np.repeat(huber_weights(norms, huber_delta), residuals.shape[1])
        weighted_t = flat_jacobian.T * weights
        hessian = weighted_t @ flat_jacobian
        gradient = weighted_t @ residuals.reshape(-1)
        damped = hessian + damping * np.diag(np.diag(hessian) + 1e-12)
        step = -np.linalg.solve(damped, gradient)
        if math.sqrt(float(step @ step)) < step_tolerance:
            break
        candidate = retract(state, step)
        new_residuals, new_jacobian = residuals_and_jacobian(candidate)
        new_norms = _row_norms(new_residuals)
        new_cost = huber_cost(new_norms, huber_delta)
        if new_cost <= cost:
            state, residuals, jacobian, norms = candidate, new_residuals, new_jacobian, new_norms
            converged = cost - new_cost <= cost_tolerance * cost
            cost = new_cost
            damping = max(damping * 0.1, 1e-10)
            if converged:
                break
        else:
            damping *= 10.0
            if damping > 1e8:
                break
    return state
