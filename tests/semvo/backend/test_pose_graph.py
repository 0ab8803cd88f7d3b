"""Keyframe pose graph: a noisy chain of relative poses with one loop closure, against truth."""

from __future__ import annotations

import numpy as np
import pytest

from semvo.backend import PoseGraph
from semvo.geometry import relative_transform

SIGMA_ROT, SIGMA_TRANS = 0.003, 0.01  # rad, m: noise injected on every odometry edge


def _circle(sim, n: int, radius: float = 5.0) -> dict[int, np.ndarray]:
    """``n`` keyframes once around a circle (the last one next to the first), looking along the path."""
    poses = {}
    for k in range(n):
        a = 2.0 * np.pi * k / n
        poses[k] = sim.transform(
            np.array([0.1 * np.sin(a), 0.0, a]), radius * np.array([np.cos(a), np.sin(a), 0.0])
        )
    return poses


def _noisy_chain(sim, rng, truth):
    """Dead-reckoned initial poses and noisy relative poses of consecutive keyframes."""
    edges, initial = {}, {0: truth[0].copy()}
    for k in range(1, len(truth)):
        noise = sim.transform(rng.normal(size=3) * SIGMA_ROT, rng.normal(size=3) * SIGMA_TRANS)
        edges[k] = relative_transform(truth[k - 1], truth[k]) @ noise
        initial[k] = initial[k - 1] @ edges[k]
    return edges, initial


def _position_errors(poses, truth):
    return np.array([np.linalg.norm(poses[k][:3, 3] - truth[k][:3, 3]) for k in truth])


def test_loop_closure_reduces_drift(sim, rng):
    truth = _circle(sim, 60)
    edges, initial = _noisy_chain(sim, rng, truth)
    graph = PoseGraph()
    for k in truth:
        graph.add_keyframe(k, initial[k])
        if k:
            graph.add_relative(k - 1, k, edges[k], SIGMA_ROT, SIGMA_TRANS)
    odometry = graph.optimize()
    chain_errors = _position_errors(odometry, truth)
    np.testing.assert_allclose(odometry[0], truth[0], atol=1e-6)  # the prior holds the first keyframe
    for k in truth:  # without a loop the optimum is the dead-reckoned chain
        np.testing.assert_allclose(odometry[k], initial[k], atol=1e-6)

    graph.add_relative(59, 0, relative_transform(truth[59], truth[0]), SIGMA_ROT, SIGMA_TRANS)
    closed = graph.optimize()
    loop_errors = _position_errors(closed, truth)
    assert chain_errors[-1] > 0.05  # drift the loop has to remove
    rms = np.sqrt(np.mean(loop_errors**2) / np.mean(chain_errors**2))
    assert rms < 0.75  # 0.2-0.6 over seeds 0-7: the loop halves the drift on average, not everywhere
    assert loop_errors[-1] < chain_errors[-1] / 4.0
    # consecutive relative poses still agree with the edges to within a few sigma
    for k in range(1, 60):
        residual = np.linalg.inv(edges[k]) @ relative_transform(closed[k - 1], closed[k])
        assert np.linalg.norm(residual[:3, 3]) < 5.0 * SIGMA_TRANS * np.sqrt(3.0)


def test_keyframes_wait_until_connected(sim):
    graph = PoseGraph()
    graph.add_keyframe(0, np.eye(4))
    far = sim.transform(np.zeros(3), np.array([1.0, 0.0, 0.0]))
    graph.add_keyframe(1, far)
    graph.add_keyframe(2, far)
    graph.add_relative(1, 2, np.eye(4), 0.01, 0.01)  # 1-2 not yet linked to the first keyframe
    poses = graph.optimize()
    np.testing.assert_allclose(poses[1], far)
    T_0_1 = sim.transform(np.zeros(3), np.array([2.0, 0.0, 0.0]))
    graph.add_relative(0, 1, T_0_1, 0.01, 0.01)
    poses = graph.optimize()
    np.testing.assert_allclose(poses[1], T_0_1, atol=1e-6)
    np.testing.assert_allclose(poses[2], T_0_1, atol=1e-6)
    assert len(graph) == 3


def test_incremental_optimize_stays_correct_over_many_keyframes(sim, rng):
    """500 keyframes around a circle 10 times, re-optimised after each (speed is measured by the
    odometry benchmark, not here)."""
    truth = _circle(sim, 50)
    graph = PoseGraph()
    T = truth[0]
    graph.add_keyframe(0, T)
    for k in range(1, 500):
        rel = relative_transform(truth[(k - 1) % 50], truth[k % 50])
        T = T @ rel
        graph.add_keyframe(k, T)
        graph.add_relative(k - 1, k, rel, SIGMA_ROT, SIGMA_TRANS)
        if k % 50 == 0:
            graph.add_relative(0, k, np.eye(4), SIGMA_ROT, SIGMA_TRANS)
        poses = graph.optimize()
    assert _position_errors(poses, {k: truth[k % 50] for k in range(500)}).max() < 1e-3


def test_bad_edges_raise(sim):
    graph = PoseGraph()
    graph.add_keyframe(0, np.eye(4))
    with pytest.raises(ValueError, match="never added"):
        graph.add_relative(0, 1, np.eye(4), 0.01, 0.01)
    with pytest.raises(ValueError, match="already"):
        graph.add_keyframe(0, np.eye(4))
    with pytest.raises(ValueError, match="rotation"):
        graph.add_keyframe(1, np.diag([2.0, 1.0, 1.0, 1.0]))
