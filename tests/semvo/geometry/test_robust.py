"""RANSAC options and stopping rule, robust least squares."""

import numpy as np
import pytest

from semvo.geometry import RansacOptions, required_iterations
from semvo.geometry.robust import huber_cost, huber_weights, robust_least_squares


def test_required_iterations():
    assert required_iterations(1.0, 5, 0.99) == 1
    assert required_iterations(0.7, 5, 0.999) == int(np.ceil(np.log(0.001) / np.log(1 - 0.7**5)))
    assert required_iterations(0.0, 3, 0.99) > 10**9


@pytest.mark.parametrize(
    "kwargs", [{"threshold_deg": 0.0}, {"confidence": 1.0}, {"confidence": 0.0}, {"max_iterations": 0}]
)
def test_options_are_validated(kwargs):
    with pytest.raises(ValueError):
        RansacOptions(**kwargs)


def test_huber_least_squares_ignores_gross_outliers():
    """Fit a 1-D location to 90 samples near 3.0 and 10 at 100: Huber lands near 3, the mean would not."""
    rng = np.random.default_rng(0)
    samples = np.concatenate([3.0 + 0.01 * rng.normal(size=90), np.full(10, 100.0)])

    def residuals_and_jacobian(x):
        return (x - samples)[:, None], np.ones((len(samples), 1, 1))

    estimate = robust_least_squares(residuals_and_jacobian, lambda x, step: x + step[0], 0.0, 0.05, 30)
    assert abs(estimate - 3.0) < 0.05
    np.testing.assert_allclose(huber_weights(np.array([0.01, 0.1]), 0.05), [1.0, 0.5])


def test_huber_cost_is_quadratic_then_linear():
    norms = np.array([0.0, 0.02, 0.05, 0.2])
    expected = 0.5 * 0.02**2 + 0.5 * 0.05**2 + 0.05 * (0.2 - 0.025)
    assert huber_cost(norms, 0.05) == pytest.approx(expected, rel=1e-12)
