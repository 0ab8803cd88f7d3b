"""Absolute pose of a calibrated camera from bearings of known world points.

Minimal solver: P3P on bearings, derived in the manner of Lambda Twist (Persson & Nordberg 2018):
the three distance equations ``|l_i y_i - l_j y_j|^2 = |x_i - x_j|^2`` in the depths ``l`` give two
homogeneous conics; a degenerate member of their pencil splits into two planes through the origin,
each cut with a conic gives the depth ratios, the scale follows, and the frames of the two
congruent triangles (camera and world) give the pose. Only dot products of unit bearings enter, so
bearings may point anywhere, including more than 90 deg from the optical axis. Every solution has
positive depths along its rays.

:func:`estimate_absolute_pose` runs P3P RANSAC on the chordal distance between each bearing and the
direction to its point (a monotonic function of their angle), optionally scoring a prior pose
first, then refines with Huber-robust Levenberg-Marquardt on the tangent-plane residual.
Internally hypotheses are ``T_cam_world`` (``X_cam = R X_world + t``); results are ``T_world_cam``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semvo.geometry._linalg import adjugate3, cross, det3, outer_rows
from semvo.geometry.robust import (
    DEFAULT_RANSAC_OPTIONS,
    RansacOptions,
    huber_knee_deg,
    ransac,
    robust_least_squares,
)
from semvo.geometry.se3 import invert_transform, make_transform, so3_exp
from semvo.geometry.sphere import normalize, tangent_basis

_SAMPLE_SIZE = 3
_BATCH_SIZE = 32
_REFINE_ROUNDS = 2
_REFINE_ITERATIONS = 10
_ROOT_IMAG_TOLERANCE = 1e-6
_PRIOR_GATE = 5.0  # points within this many inlier thresholds of the prior pose seed its refinement


@dataclass(frozen=True)
class AbsolutePoseResult:
    """Camera pose estimated from 2D-3D correspondences."""

    T_world_cam: np.ndarray
    """``[4, 4]`` pose of the camera (maps camera to world coordinates); identity when nothing was found."""
    inliers: np.ndarray
    """``[N]`` bool, angle between bearing and direction to the point below the threshold."""
    iterations: int
    """Number of P3P RANSAC samples drawn."""


def _distance_quadrics(cosines: np.ndarray) -> np.ndarray:
    """``[K, 3, 3, 3]`` matrices ``M_ij`` with ``l^T M_ij l = |l_i y_i - l_j y_j|^2`` for pairs 01, 02, 12.

    ``cosines [K, 3]``: ``y0.y1``, ``y0.y2``, ``y1.y2``.
    """
    quadrics = np.zeros((len(cosines), 3, 3, 3))
    for pair, (i, j) in enumerate([(0, 1), (0, 2), (1, 2)]):
        quadrics[:, pair, i, i] = quadrics[:, pair, j, j] = 1.0
        quadrics[:, pair, i, j] = quadrics[:, pair, j, i] = -cosines[:, pair]
    return quadrics


@np.errstate(invalid="ignore", divide="ignore")  # degenerate samples give NaN, dropped at the end
def _p3p(bearings: np.ndarray, points: np.ndarray) -> np.ndarray:
    """All P3P solutions of ``K`` samples ``bearings, points [K, 3, 3]``: ``T_cam_world [M <= 4K, 4, 4]``."""
    pairs = ([0, 0, 1], [1, 2, 2])
    cosines = np.sum(bearings[:, pairs[0]] * bearings[:, pairs[1]], axis=2)  # [K, 3]
    squared = np.sum((points[:, pairs[0]] - points[:, pairs[1]]) ** 2, axis=2)  # a01, a02, a12
    M01, M02, M12 = np.moveaxis(_distance_quadrics(cosines), 1, 0)
    # l^T M_ij l / a_ij = 1 for every pair: two homogeneous conics through the solutions
    D1 = squared[:, 2, None, None] * M01 - squared[:, 0, None, None] * M12
    D2 = squared[:, 2, None, None] * M02 - squared[:, 1, None, None] * M12
    D1 /= np.linalg.norm(D1, axis=(1, 2), keepdims=True)
    D2 /= np.linalg.norm(D2, axis=(1, 2), keepdims=True)
    # det(a D1 + b D2) = c0 a^3 + c1 a^2 b + c2 a b^2 + c3 b^3; solve for the larger of a, b set to 1
    c0, c3 = det3(D1), det3(D2)
    c1 = np.trace(adjugate3(D1) @ D2, axis1=1, axis2=2)
    c2 = np.trace(adjugate3(D2) @ D1, axis1=1, axis2=2)
    in_b = np.abs(c3) >= np.abs(c0)  # monic in b (a = 1), else monic in a (b = 1)
    lead = np.where(in_b, c3, c0)
    monic = np.where(in_b[:, None], np.stack([c2, c1, c0], 1), np.stack([c1, c2, c3], 1)) / lead[:, None]
    companion = np.zeros((len(D1), 3, 3))
    companion[:, 0] = -monic
    companion[:, 1, 0] = companion[:, 2, 1] = 1.0
    finite = np.all(np.isfinite(companion), axis=(1, 2)) & np.all(np.isfinite(D1 + D2), axis=(1, 2))
    companion[~finite] = D1[~finite] = D2[~finite] = 0.0  # LAPACK refuses NaN
    roots = np.linalg.eigvals(companion)  # [K, 3]
    real = np.abs(roots.imag) <= _ROOT_IMAG_TOLERANCE * (1.0 + np.abs(roots.real))
    a = np.where(in_b[:, None], 1.0, roots.real)
    b = np.where(in_b[:, None], roots.real, 1.0)
    degenerate = a[..., None, None] * D1[:, None] + b[..., None, None] * D2[:, None]  # [K, 3, 3, 3]
    values, vectors = np.linalg.eigh(degenerate)  # ascending: negative, ~zero, positive for a line pair
    spread = np.minimum(values[..., 2], -values[..., 0])
    score = np.where(real, spread / (np.abs(values[..., 1]) + 1e-12 * np.abs(values).max(-1)), -np.inf)
    best = np.argmax(score, axis=1)
    pick = np.arange(len(D1))
    values, vectors = values[pick, best], vectors[pick, best]  # [K, 3], [K, 3, 3]
    ok = finite & np.isfinite(score[pick, best]) & (values[:, 2] > 0.0) & (values[:, 0] < 0.0)
    slope = np.sqrt(-values[:, 0] / values[:, 2])
    u_neg, u_null, u_pos = vectors[:, :, 0], vectors[:, :, 1], vectors[:, :, 2]
    # sigma+ (u+.l)^2 + sigma- (u-.l)^2 = 0  <=>  l lies on a plane with normal u+ -/+ slope u-
    normals = u_pos[:, None] + np.array([1.0, -1.0])[None, :, None] * slope[:, None, None] * u_neg[:, None]
    in_plane = normalize(cross(normals, u_null[:, None]))  # [K, 2, 3]; plane basis (u_null, in_plane)
    plane = np.stack([np.broadcast_to(u_null[:, None], in_plane.shape), in_plane], axis=2)  # [K, 2, 2, 3]
    # restrict the conic (D1 or D2, whichever is not ~ the degenerate member) to each plane
    conic = np.where((np.abs(b) >= np.abs(a))[pick, best, None, None], D1, D2)
    restricted = plane @ conic[:, None] @ np.swapaxes(plane, 2, 3)  # [K, 2, 2, 2]
    A, B, C = restricted[..., 0, 0], restricted[..., 0, 1], restricted[..., 1, 1]
    root = np.sqrt(B**2 - A * C)
    signs = np.array([1.0, -1.0])
    first = np.abs(A) >= np.abs(C)
    coord0 = np.where(first[..., None], -B[..., None] + signs * root[..., None], C[..., None])
    coord1 = np.where(first[..., None], A[..., None], -B[..., None] + signs * root[..., None])
    directions = coord0[..., None] * plane[:, :, None, 0] + coord1[..., None] * plane[:, :, None, 1]
    directions = directions.reshape(len(D1), 4, 3)  # depth directions, up to scale
    total_quadric = M01 + M02 + M12
    quadratic = np.einsum("kmi,kij,kmj->km", directions, total_quadric, directions)
    depths = directions * np.sqrt(squared.sum(1)[:, None] / quadratic)[..., None]
    depths *= np.where(depths.sum(-1, keepdims=True) < 0.0, -1.0, 1.0)
    valid = ok[:, None] & np.all(np.isfinite(depths) & (depths > 0.0), axis=-1)
    sample = np.nonzero(valid)[0]
    points_cam = depths[valid][..., None] * bearings[sample]  # [M, 3, 3]
    points_world = points[sample]
    # the triangles are congruent: the rotation maps the world triangle's frame to the camera one's
    R = _triad(points_cam) @ np.swapaxes(_triad(points_world), 1, 2)
    t = points_cam[:, 0] - np.einsum("mij,mj->mi", R, points_world[:, 0])
    return make_transform(R, t)


def _triad(points: np.ndarray) -> np.ndarray:
    """Orthonormal frames ``[M, 3, 3]`` (columns) attached to triangles ``points [M, 3, 3]``."""
    first = normalize(points[:, 1] - points[:, 0])
    second = normalize(cross(first, points[:, 2] - points[:, 0]))
    return np.stack([first, second, cross(first, second)], axis=2)


def p3p(bearings_cam: np.ndarray, points_world: np.ndarray) -> np.ndarray:
    """All poses ``T_world_cam [M <= 4, 4, 4]`` seeing ``points_world [3, 3]`` along ``bearings_cam [3, 3]``.

    Every returned pose places the three points at positive depth along their bearings.
    """
    bearings = normalize(np.asarray(bearings_cam, dtype=float))
    points = np.asarray(points_world, dtype=float)
    if bearings.shape != (3, 3) or points.shape != (3, 3):
        raise ValueError(f"p3p needs [3, 3] bearings and points, got {bearings.shape}, {points.shape}")
    return invert_transform(_p3p(bearings[None], points[None]))


def _pose_products(bearings: np.ndarray, points_world: np.ndarray) -> tuple[np.ndarray, ...]:
    """Terms of :func:`_chordal_errors_sq`: ``outer_rows(b, X)``, ``b^T``, ``X^T``, ``|X|^2``."""
    return outer_rows(bearings, points_world), bearings.T, points_world.T, np.sum(points_world**2, axis=1)


def _chordal_errors_sq(T_cam_world: np.ndarray, products: tuple[np.ndarray, ...]) -> np.ndarray:
    """``|b - normalize(R X + t)|^2 = 2 - 2 cos(angle)`` for poses ``T_cam_world [K, 4, 4]``: ``[K, N]``."""
    bearing_point, bearings_t, points_t, points_sq = products
    R, t = T_cam_world[:, :3, :3], T_cam_world[:, :3, 3]
    along = R.reshape(-1, 9) @ bearing_point + t @ bearings_t  # b . (R X + t)
    rotated_t = np.einsum("kji,kj->ki", R, t)  # R^T t
    distance_sq = points_sq + 2.0 * (rotated_t @ points_t) + np.sum(t**2, axis=1)[:, None]  # |R X + t|^2
    return 2.0 - 2.0 * along / np.sqrt(np.maximum(distance_sq, 1e-300))


def tangent_residuals(
    state: tuple[np.ndarray, np.ndarray], bearings: np.ndarray, basis: np.ndarray, points_world: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Tangent-plane residuals ``[N, 2]`` of ``normalize(R X + t)`` at each bearing, Jacobian ``[N, 2, 6]``.

    ``basis [N, 2, 3]``: tangent basis of each bearing.
    Tangent step ``(w, v)``: ``R <- exp(w) R``, ``t <- exp(w) t + v``.
    """
    R, t = state
    points_cam = points_world @ R.T + t
    inverse_distance = 1.0 / np.sqrt(np.einsum("nj,nj->n", points_cam, points_cam))
    unit = points_cam * inverse_distance[:, None]
    residuals = np.einsum("nkj,nj->nk", basis, unit)
    # d unit = (I - u u^T) / |X| d X_cam, d X_cam = w x X_cam + v
    jacobian = np.empty((len(points_cam), 2, 6))
    projected = jacobian[..., 3:]  # [N, 2, 3], written in place
    np.multiply(basis - residuals[..., None] * unit[:, None], inverse_distance[:, None, None], out=projected)
    x, y, z = (points_cam[:, None, i] for i in range(3))  # [N, 1] each
    px, py, pz = projected[..., 0], projected[..., 1], projected[..., 2]
    jacobian[..., 0] = y * pz - z * py  # X_cam x projected row
    jacobian[..., 1] = z * px - x * pz
    jacobian[..., 2] = x * py - y * px
    return residuals, jacobian


def retract_pose(state: tuple[np.ndarray, np.ndarray], step: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pose state (R_cam_world [3, 3], t [3]) moved by the tangent step ``(w, v)`` [6] of
    `tangent_residuals`."""
    rotation = so3_exp(step[:3])
    return rotation @ state[0], rotation @ state[1] + step[3:]


def refine_absolute_pose(
    bearings_cam: np.ndarray,
    points_world: np.ndarray,
    T_world_cam: np.ndarray,
    huber_threshold_deg: float = 0.5,
    max_iterations: int = 10,
) -> np.ndarray:
    """Refine ``T_world_cam [4, 4]`` on ``[N, 3]`` inlier bearings / world points (``N >= 3``).

    Levenberg-Marquardt over SE(3) on the tangent-plane residual (about the sine of the angle between
    bearing and direction to the point), Huber loss with knee ``sin(huber_threshold_deg)``.
    """
    bearings, points = _check_correspondences(bearings_cam, points_world)
    T_cam_world = invert_transform(np.asarray(T_world_cam, dtype=float))
    return invert_transform(_refine(T_cam_world, bearings, points, huber_threshold_deg, max_iterations))


def _refine(
    T_cam_world: np.ndarray, bearings: np.ndarray, points: np.ndarray, knee_deg: float, max_iterations: int
) -> np.ndarray:
    """:func:`refine_absolute_pose` on validated input, in and out as ``T_cam_world [4, 4]``."""
    basis = tangent_basis(bearings)
    R, t = robust_least_squares(
        lambda state: tangent_residuals(state, bearings, basis, points),
        retract_pose,
        (T_cam_world[:3, :3], T_cam_world[:3, 3]),
        huber_delta=np.sin(np.radians(knee_deg)),
        max_iterations=max_iterations,
    )
    return make_transform(R, t)


def estimate_absolute_pose(
    bearings_cam: np.ndarray,
    points_world: np.ndarray,
    options: RansacOptions = DEFAULT_RANSAC_OPTIONS,
    rng: np.random.Generator | int = 0,
    T_world_cam_prior: np.ndarray | None = None,
) -> AbsolutePoseResult:
    """Robust ``T_world_cam`` from ``[N, 3]`` bearings (camera frame) of ``[N, 3]`` world points, ``N >= 3``.

    ``options.threshold_deg`` bounds the angle between an inlier's bearing and the direction to its
    point. ``T_world_cam_prior`` (e.g. the motion-model prediction) is scored before any sample,
    together with its refinement on the points near it: when they explain most points, adaptive
    stopping ends RANSAC after few samples. ``rng`` (a Generator or a seed) makes the result
    deterministic. No inliers means failure (``T_world_cam`` is then the prior or the identity).
    """
    bearings, points = _check_correspondences(bearings_cam, points_world)
    rng = np.random.default_rng(rng)
    threshold_sq = 2.0 - 2.0 * np.cos(np.radians(options.threshold_deg))
    products = _pose_products(bearings, points)
    initial = None
    if T_world_cam_prior is not None:
        initial = _seed_from_prior(
            np.asarray(T_world_cam_prior, dtype=float), bearings, points, products, options
        )
    T_cam_world, inliers, iterations = ransac(
        len(bearings),
        _SAMPLE_SIZE,
        lambda samples: _p3p(bearings[samples], points[samples]),
        lambda poses: _chordal_errors_sq(poses, products),
        threshold_sq,
        options,
        rng,
        _BATCH_SIZE,
        initial_models=initial,
    )
    if T_cam_world is None:
        fallback = np.eye(4) if T_world_cam_prior is None else np.asarray(T_world_cam_prior, dtype=float)
        return AbsolutePoseResult(fallback, inliers, iterations)
    for _ in range(_REFINE_ROUNDS):
        if inliers.sum() < _SAMPLE_SIZE:
            break
        errors_sq = _chordal_errors_sq(T_cam_world[None], products)[0]
        knee_deg = huber_knee_deg(errors_sq[inliers], options.threshold_deg)
        T_cam_world = _refine(T_cam_world, bearings[inliers], points[inliers], knee_deg, _REFINE_ITERATIONS)
        inliers = _chordal_errors_sq(T_cam_world[None], products)[0] < threshold_sq
    return AbsolutePoseResult(invert_transform(T_cam_world), inliers, iterations)


def _seed_from_prior(
    T_world_cam_prior: np.ndarray,
    bearings: np.ndarray,
    points: np.ndarray,
    products: tuple[np.ndarray, ...],
    options: RansacOptions,
) -> np.ndarray:
    """RANSAC's first hypotheses ``T_cam_world [1 or 2, 4, 4]``: the prior and, when enough points lie
    within ``_PRIOR_GATE`` thresholds of it, the prior refined on them (a prediction is rarely within
    the inlier threshold itself)."""
    T_cam_world = invert_transform(T_world_cam_prior)
    gate_deg = min(_PRIOR_GATE * options.threshold_deg, 89.0)
    near = _chordal_errors_sq(T_cam_world[None], products)[0] < 2.0 - 2.0 * np.cos(np.radians(gate_deg))
    if near.sum() < 2 * _SAMPLE_SIZE:
        return T_cam_world[None]
    refined = _refine(T_cam_world, bearings[near], points[near], options.threshold_deg, _REFINE_ITERATIONS)
    return np.stack([T_cam_world, refined])


def _check_correspondences(
    bearings_cam: np.ndarray, points_world: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Validate ``[N, 3]`` finite non-zero bearings and finite world points, ``N >= 3``; unit bearings."""
    bearings = np.asarray(bearings_cam, dtype=float)
    points = np.asarray(points_world, dtype=float)
    if bearings.ndim != 2 or bearings.shape[1] != 3 or bearings.shape != points.shape:
        raise ValueError(f"bearings and points must be [N, 3] each, got {bearings.shape}, {points.shape}")
    if len(bearings) < _SAMPLE_SIZE:
        raise ValueError(f"need at least {_SAMPLE_SIZE} correspondences, got {len(bearings)}")
    bearings = normalize(bearings)
    if not (np.all(np.isfinite(bearings)) and np.all(np.isfinite(points))):
        raise ValueError("bearings and points must be finite (and bearings non-zero)")
    return bearings, points
