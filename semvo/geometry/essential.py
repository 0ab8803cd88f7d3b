"""Relative pose of two calibrated cameras from bearing correspondences, on the sphere.

Model: a point seen along unit bearing ``b1`` in camera 1 and ``b2`` in camera 2, with
``X_cam2 = R @ X_cam1 + t`` (``T_cam2_cam1 = [R | t]``), satisfies ``b2^T E b1 = 0`` for the
essential matrix ``E = [t]x R``. Bearings may point anywhere, including behind the image plane:
the minimal solver, the error and the refinement only use dot and cross products of unit vectors,
and cheirality is judged by the signed depths along both rays, never by ``z > 0``.

Pipeline of :func:`estimate_essential`: 5-point RANSAC (Stewenius' Groebner-basis solver) on the
angular epipolar error -> rotation-only check for lack of parallax -> decomposition with
cheirality -> Huber-robust Gauss-Newton / LM of ``(R, t)``, ``|t| = 1``, on the inliers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semvo.geometry._linalg import cross_rows, outer_rows
from semvo.geometry.robust import (
    DEFAULT_RANSAC_OPTIONS,
    RansacOptions,
    huber_knee_deg,
    ransac,
    robust_least_squares,
)
from semvo.geometry.rotation import chordal_errors_sq, fit_rotation, parallax_deg
from semvo.geometry.se3 import make_transform, skew, so3_exp
from semvo.geometry.sphere import check_bearing_pairs, normalize, tangent_basis
from semvo.geometry.triangulation import midpoint_depths

_SAMPLE_SIZE = 5
_BATCH_SIZE = 16
_REFINE_ROUNDS = 2
_REFINE_ITERATIONS = 10
_PARALLAX_CHECK_ITERATIONS = 32

# Monomials of degree <= 3 in the null-space coordinates (x, y, z), as exponents, in the column order
# of the 10 x 20 constraint matrix: the 10 cubics, then the quotient-ring basis x^2, ..., 1.
_MONOMIALS = np.array([
    (3, 0, 0), (2, 1, 0), (2, 0, 1), (1, 2, 0), (1, 1, 1), (1, 0, 2), (0, 3, 0), (0, 2, 1), (0, 1, 2),
    (0, 0, 3), (2, 0, 0), (1, 1, 0), (1, 0, 1), (0, 2, 0), (0, 1, 1), (0, 0, 2), (1, 0, 0), (0, 1, 0),
    (0, 0, 1), (0, 0, 0),
])  # fmt: skip
# The cubic constraints are recovered from their values at 20 nodes that determine a cubic uniquely:
# the degree-3 simplex lattice {(i, j, k) : i + j + k <= 3}, shifted to condition the fit (cond ~ 80).
_NODES = np.array([(i, j, k) for i in range(4) for j in range(4) for k in range(4) if i + j + k <= 3]) - 0.75
_NODES_XYZ1 = np.hstack([_NODES, np.ones((len(_NODES), 1))])  # [20, 4]
_MONOMIALS_FROM_VALUES = np.linalg.inv(np.prod(_NODES[:, None, :] ** _MONOMIALS[None], axis=2))  # [20, 20]


@dataclass(frozen=True)
class EssentialResult:
    """Relative pose ``T_cam2_cam1`` estimated from two sets of bearings."""

    R: np.ndarray
    """``[3, 3]`` rotation ``R_cam2_cam1``."""
    t: np.ndarray
    """``[3]`` unit translation ``t_cam2_cam1`` (scale unknown); zeros when ``degenerate``."""
    inliers: np.ndarray
    """``[N]`` bool, angular epipolar error below the threshold (rotation-model error when degenerate)."""
    iterations: int
    """Number of 5-point RANSAC samples drawn."""
    parallax_deg: float
    """Median angle between ``R_rot b1`` and ``b2`` over the inliers, ``R_rot`` the best rotation-only fit."""
    degenerate: bool
    """True when ``parallax_deg < min_parallax_deg`` or no essential matrix was found: then ``R`` is the
    rotation-only fit, ``t`` is zero and the translation direction is not observable."""

    @property
    def T_cam2_cam1(self) -> np.ndarray:
        """``[4, 4]`` transform mapping camera-1 coordinates to camera-2 coordinates (unit baseline)."""
        return make_transform(self.R, self.t)


def essential_from_pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``E = [t]x R`` for ``T_cam2_cam1 = [R | t]``: ``[..., 3, 3]``."""
    return skew(t) @ R


def _epipolar_products(b1: np.ndarray, b2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-correspondence products ``b2 b1^T``, ``b1 b1^T``, ``b2 b2^T``, each as ``outer_rows [9, N]``."""
    return outer_rows(b2, b1), outer_rows(b1, b1), outer_rows(b2, b2)


def _epipolar_errors_sq(E: np.ndarray, products: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """Mean squared sine of the angles bearing-to-epipolar-plane in both images: ``E [K, 3, 3] -> [K, N]``.

    ``b2^T E b1`` over ``|E b1|`` (normal of the epipolar plane in image 2) and over ``|E^T b2|`` (image 1).
    """
    b2_b1, b1_b1, b2_b2 = products
    algebraic = E.reshape(-1, 9) @ b2_b1
    norm_sq_2 = (np.swapaxes(E, 1, 2) @ E).reshape(-1, 9) @ b1_b1  # |E b1|^2
    norm_sq_1 = (E @ np.swapaxes(E, 1, 2)).reshape(-1, 9) @ b2_b2  # |E^T b2|^2
    tiny = 1e-300
    return 0.5 * algebraic**2 * (1.0 / np.maximum(norm_sq_2, tiny) + 1.0 / np.maximum(norm_sq_1, tiny))


def epipolar_error_rad(E: np.ndarray, bearings_cam1: np.ndarray, bearings_cam2: np.ndarray) -> np.ndarray:
    """Angular epipolar error in radians, ``[N]``, of ``[N, 3]`` bearing pairs under ``E [3, 3]``.

    ``arcsin`` of the root mean square of two sines: of the angle between ``b2`` and its epipolar plane
    (normal ``E b1``) and of the angle between ``b1`` and its epipolar plane (normal ``E^T b2``).
    """
    products = _epipolar_products(normalize(bearings_cam1), normalize(bearings_cam2))
    errors_sq = _epipolar_errors_sq(np.asarray(E, dtype=float)[None], products)[0]
    return np.arcsin(np.minimum(np.sqrt(errors_sq), 1.0))


@np.errstate(invalid="ignore", divide="ignore")  # degenerate samples give NaN, dropped at the end
def _five_point(b1: np.ndarray, b2: np.ndarray) -> np.ndarray:
    """All real essential matrices of ``K`` minimal samples ``b1, b2 [K, 5, 3]``: ``[M, 3, 3]``, unit norm.

    E = x X + y Y + z Z + W over the null space of the 5 epipolar constraints; the 10 cubic constraints
    (det E = 0 and 2 E E^T E - tr(E E^T) E = 0), fitted exactly from their values at 20 nodes, are
    reduced by Gauss-Jordan elimination, and the action matrix of multiplication by x gives up to 10
    solutions as its eigenvectors (Stewenius 2006).
    """
    count = len(b1)
    constraints = np.einsum("kni,knj->knij", b2, b1).reshape(count, 5, 9)
    null_space = np.linalg.qr(np.swapaxes(constraints, 1, 2), mode="complete")[0][:, :, 5:]
    basis = np.swapaxes(null_space, 1, 2)  # [K, 4, 9]: X, Y, Z, W
    E = (_NODES_XYZ1 @ basis).reshape(count, len(_NODES), 3, 3)  # E at each node
    EEt = E @ np.swapaxes(E, 2, 3)
    trace = np.trace(EEt, axis1=2, axis2=3)[..., None, None]
    trace_constraints = (2.0 * EEt @ E - trace * E).reshape(count, len(_NODES), 9)
    det = np.linalg.det(E)[..., None]
    values = np.concatenate([det, trace_constraints], axis=2)  # [K, 20 nodes, 10 constraints]
    system = np.swapaxes(_MONOMIALS_FROM_VALUES @ values, 1, 2)  # [K, 10, 20] coefficients
    system /= np.maximum(np.linalg.norm(system, axis=2, keepdims=True), 1e-300)
    leading, rest = system[:, :, :10], system[:, :, 10:]
    solvable = np.abs(np.linalg.det(leading)) > 1e-30  # exactly singular would raise in solve
    leading[~solvable] = np.eye(10)
    reduced = np.linalg.solve(leading, rest)
    solvable &= np.all(np.isfinite(reduced), axis=(1, 2))
    reduced[~solvable] = 0.0
    # x * [x^2, xy, xz, y^2, yz, z^2, x, y, z, 1]: the first six land on reduced cubics, the rest in the basis
    action = np.zeros((count, 10, 10))
    action[:, :6] = -reduced[:, :6]
    action[:, 6, 0] = action[:, 7, 1] = action[:, 8, 2] = action[:, 9, 6] = 1.0
    eigenvalues, eigenvectors = np.linalg.eig(action)
    vectors = eigenvectors.real
    real = np.abs(eigenvalues.imag) <= 1e-9 * (1.0 + np.abs(eigenvalues.real))
    usable = real & solvable[:, None] & (np.abs(vectors[:, 9]) > 1e-12)
    x = eigenvalues.real
    y = vectors[:, 7] / vectors[:, 9]
    z = vectors[:, 8] / vectors[:, 9]
    coefficients = np.where(usable[..., None], np.stack([x, y, z, np.ones_like(x)], axis=-1), 0.0)
    solutions = (coefficients @ basis)[usable].reshape(-1, 3, 3)  # [M, 3, 3]
    solutions /= np.linalg.norm(solutions, axis=(1, 2), keepdims=True)
    return solutions[np.all(np.isfinite(solutions), axis=(1, 2))]


def five_point(bearings_cam1: np.ndarray, bearings_cam2: np.ndarray) -> np.ndarray:
    """Essential matrices ``[M <= 10, 3, 3]`` (unit Frobenius norm) of exactly 5 bearing pairs ``[5, 3]``."""
    b1, b2 = check_bearing_pairs(bearings_cam1, bearings_cam2, _SAMPLE_SIZE)
    if len(b1) != _SAMPLE_SIZE:
        raise ValueError(f"five_point needs exactly 5 correspondences, got {len(b1)}")
    return _five_point(b1[None], b2[None])


def decompose_essential(E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The four ``(R, t)`` with ``[t]x R ∝ E`` and ``|t| = 1``: ``R [4, 3, 3]``, ``t [4, 3]``."""
    U, _, Vt = np.linalg.svd(np.asarray(E, dtype=float))
    # the third singular value is zero: flipping the matching singular vectors leaves E unchanged
    if np.linalg.det(U) < 0:
        U[:, 2] *= -1.0
    if np.linalg.det(Vt) < 0:
        Vt[2] *= -1.0
    W = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    R_a, R_b = U @ W @ Vt, U @ W.T @ Vt
    t = U[:, 2]
    return np.stack([R_a, R_a, R_b, R_b]), np.stack([t, -t, t, -t])


def _depths(R: np.ndarray, t: np.ndarray, b1_rows: np.ndarray, b2_rows: np.ndarray) -> np.ndarray:
    """Signed depths ``[2, N]`` along ``b1``, ``b2`` (rows ``[3, N]``) of the midpoints triangulated with
    ``T_cam2_cam1 = [R | t]``; in camera-2 coordinates the rays are ``t + s1 R b1`` and ``s2 b2``."""
    return np.stack(midpoint_depths(R @ b1_rows, b2_rows, -t[:, None]))


def _select_pose(E: np.ndarray, b1_rows: np.ndarray, b2_rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The decomposition ``(R, t)`` of ``E`` with the most points in front of both cameras."""
    rotations, translations = decompose_essential(E)
    best, best_count = None, -1
    for R, t in zip(rotations[::2], translations[::2], strict=True):
        depths = _depths(R, t, b1_rows, b2_rows)
        # depths are linear in t: the candidate with -t has the same points with negated depths
        for sign in (1.0, -1.0):
            count = int(np.sum(np.all(sign * depths > 0.0, axis=0)))
            if count > best_count:
                best, best_count = (R, sign * t), count
    return best


def pose_from_essential(
    E: np.ndarray, bearings_cam1: np.ndarray, bearings_cam2: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The decomposition of ``E`` that puts most points in front of both cameras.

    A point is in front when its triangulated depths along BOTH bearings are positive (rays beyond
    90 deg from the optical axis are fine). Returns ``R [3, 3]``, unit ``t [3]`` and the ``[N]`` bool
    mask of points in front.
    """
    b1, b2 = check_bearing_pairs(bearings_cam1, bearings_cam2, 1)
    b1_rows, b2_rows = b1.T, b2.T
    R, t = _select_pose(np.asarray(E, dtype=float), b1_rows, b2_rows)
    return R, t, np.all(_depths(R, t, b1_rows, b2_rows) > 0.0, axis=0)


RelativeState = tuple[np.ndarray, np.ndarray, np.ndarray]
"""The refined relative pose: R [3, 3], unit t [3] and tangent_basis(t) [2, 3]."""


def epipolar_residuals(
    state: RelativeState, b1_rows: np.ndarray, b2_rows: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Sines bearing-to-epipolar-plane in both images ``[N, 2]`` and their Jacobian ``[N, 2, 5]``.

    Bearings as rows ``[3, N]``. Tangent step ``(w, d)``: ``R <- exp(w) R``,
    ``t <- normalize(t + d @ basis)``.
    """
    R, t, basis = state
    t_cross = skew(t)
    rotated = R @ b1_rows  # R b1
    normal2 = t_cross @ rotated  # E b1: normal of the epipolar plane in image 2
    normal1 = -t_cross @ b2_rows  # b2 x t = R E^T b2, same norm as E^T b2 (the normal in image 1)
    algebraic = np.sum(rotated * normal1, axis=0)  # b2^T E b1
    inverse2 = 1.0 / np.sqrt(np.sum(normal2**2, axis=0))
    inverse1 = 1.0 / np.sqrt(np.sum(normal1**2, axis=0))
    r2, r1 = algebraic * inverse2, algebraic * inverse1
    g2 = (b2_rows - r2 * inverse2 * normal2) * inverse2  # d r2 / d normal2
    g1 = (rotated - r1 * inverse1 * normal1) * inverse1  # d r1 / d normal1
    jacobian2 = np.concatenate([cross_rows(rotated, -t_cross @ g2), basis @ cross_rows(rotated, g2)])
    jacobian1 = np.concatenate([cross_rows(rotated, normal1 * inverse1), basis @ cross_rows(g1, b2_rows)])
    return np.stack([r2, r1], axis=1), np.stack([jacobian2.T, jacobian1.T], axis=1)


def retract_relative(state: RelativeState, step: np.ndarray) -> RelativeState:
    R, t, basis = state
    t = t + step[3:] @ basis
    t /= np.linalg.norm(t)
    return so3_exp(step[:3]) @ R, t, tangent_basis(t)


def refine_relative_pose(
    R: np.ndarray,
    t: np.ndarray,
    bearings_cam1: np.ndarray,
    bearings_cam2: np.ndarray,
    huber_threshold_deg: float = 0.5,
    max_iterations: int = 10,
) -> tuple[np.ndarray, np.ndarray]:
    """Refine ``T_cam2_cam1 = [R | t]`` on ``[N, 3]`` inlier bearing pairs (``N >= 5``), keeping ``|t| = 1``.

    Levenberg-Marquardt on the sines of the angles between each bearing and its epipolar plane
    (both images), Huber loss with knee ``sin(huber_threshold_deg)``. Returns ``(R, t)``.
    """
    b1, b2 = check_bearing_pairs(bearings_cam1, bearings_cam2, _SAMPLE_SIZE)
    return _refine(np.asarray(R, dtype=float), normalize(t), b1.T, b2.T, huber_threshold_deg, max_iterations)


def _refine(
    R: np.ndarray,
    t: np.ndarray,
    b1_rows: np.ndarray,
    b2_rows: np.ndarray,
    knee_deg: float,
    max_iterations: int,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`refine_relative_pose` on bearings given as rows ``[3, N]``."""
    R, t, _ = robust_least_squares(
        lambda state: epipolar_residuals(state, b1_rows, b2_rows),
        retract_relative,
        (R, t, tangent_basis(t)),
        huber_delta=np.sin(np.radians(knee_deg)),
        max_iterations=max_iterations,
    )
    return R, t


def estimate_essential(
    bearings_cam1: np.ndarray,
    bearings_cam2: np.ndarray,
    options: RansacOptions = DEFAULT_RANSAC_OPTIONS,
    rng: np.random.Generator | int = 0,
    min_parallax_deg: float = 1.0,
) -> EssentialResult:
    """Robust relative pose ``T_cam2_cam1`` from ``[N, 3]`` bearing pairs (``N >= 5``).

    ``options.threshold_deg`` bounds the angular epipolar error of an inlier; ``rng`` (a Generator or a
    seed) makes the result deterministic. When the inliers are explained by a pure rotation to within
    ``min_parallax_deg`` (median), the result is ``degenerate``: rotation-only ``R``, ``t = 0``.
    """
    b1, b2 = check_bearing_pairs(bearings_cam1, bearings_cam2, _SAMPLE_SIZE)
    rng = np.random.default_rng(rng)
    threshold_sq = np.sin(np.radians(options.threshold_deg)) ** 2
    products = _epipolar_products(b1, b2)
    E, inliers, iterations = ransac(
        len(b1),
        _SAMPLE_SIZE,
        lambda samples: _five_point(b1[samples], b2[samples]),
        lambda candidates: _epipolar_errors_sq(candidates, products),
        threshold_sq,
        options,
        rng,
        _BATCH_SIZE,
    )
    check_options = RansacOptions(options.threshold_deg, options.confidence, _PARALLAX_CHECK_ITERATIONS)
    if E is None:  # every sample was degenerate (e.g. identical bearings): only a rotation can be told
        inliers = np.ones(len(b1), dtype=bool)
    rotation = fit_rotation(b1[inliers], b2[inliers], check_options, rng)
    parallax = parallax_deg(b1[inliers], b2[inliers], rotation.R)
    if E is None or parallax < min_parallax_deg:
        rotation_threshold_sq = 2.0 - 2.0 * np.cos(np.radians(options.threshold_deg))
        rotation_inliers = chordal_errors_sq(rotation.R, b1, b2) < rotation_threshold_sq
        return EssentialResult(rotation.R, np.zeros(3), rotation_inliers, iterations, parallax, True)
    b1_rows, b2_rows = np.ascontiguousarray(b1.T), np.ascontiguousarray(b2.T)
    R, t = _select_pose(E, b1_rows[:, inliers], b2_rows[:, inliers])
    for _ in range(_REFINE_ROUNDS):
        # refine on inliers in front of both cameras: an outlier ray that grazes its epipolar plane
        # is often behind one of them, and a handful of those visibly pull the translation
        used = inliers & np.all(_depths(R, t, b1_rows, b2_rows) > 0.0, axis=0)
        knee_deg = huber_knee_deg(_epipolar_errors_sq(E[None], products)[0][used], options.threshold_deg)
        R, t = _refine(R, t, b1_rows[:, used], b2_rows[:, used], knee_deg, _REFINE_ITERATIONS)
        E = essential_from_pose(R, t)
        inliers = _epipolar_errors_sq(E[None], products)[0] < threshold_sq
    return EssentialResult(R, t, inliers, iterations, parallax, False)
