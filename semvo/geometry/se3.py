"""Rigid-body helpers: homogeneous transforms, cross-product matrices, SO(3) exp / log, rotation fits.

Frames follow docs/ARCHITECTURE.md: ``T_a_b`` is a 4x4 matrix that maps coordinates in frame ``b``
to frame ``a`` (``X_a = R_a_b @ X_b + t_a_b``), so ``compose(T_a_b, T_b_c)`` is ``T_a_c`` and
``invert_transform(T_a_b)`` is ``T_b_a``. Rotation vectors are axis * angle, in radians.
Every function broadcasts over leading batch dimensions ``[...]``.
"""

from __future__ import annotations

import math

import numpy as np

_TAYLOR_ANGLE = 1e-4  # below this angle (rad) the Rodrigues coefficients use their Taylor series


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix, ``skew(v) @ w == cross(v, w)``: ``[..., 3] -> [..., 3, 3]``."""
    v = np.asarray(v, dtype=float)
    K = np.zeros(v.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return K


def so3_exp(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues): ``[..., 3] -> [..., 3, 3]``."""
    rotvec = np.asarray(rotvec, dtype=float)
    if rotvec.shape == (3,):
        return _so3_exp_one(rotvec)
    theta = np.linalg.norm(rotvec, axis=-1)[..., None, None]
    small = theta < _TAYLOR_ANGLE
    safe = np.where(small, 1.0, theta)
    sin_over = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    cos_over = np.where(small, 0.5 - theta**2 / 24.0, 2.0 * np.sin(0.5 * safe) ** 2 / safe**2)
    K = skew(rotvec)
    return np.eye(3) + sin_over * K + cos_over * (K @ K)


def _so3_exp_one(rotvec: np.ndarray) -> np.ndarray:
    """:func:`so3_exp` of one ``[3]`` vector in scalar arithmetic: the solvers' steps call it in
    their inner loops, where the batched version's array overhead was most of its time."""
    x, y, z = float(rotvec[0]), float(rotvec[1]), float(rotvec[2])
    theta_sq = x * x + y * y + z * z
    if theta_sq < _TAYLOR_ANGLE**2:
        a, b = 1.0 - theta_sq / 6.0, 0.5 - theta_sq / 24.0
    else:
        theta = math.sqrt(theta_sq)
        a, b = math.sin(theta) / theta, 2.0 * math.sin(0.5 * theta) ** 2 / theta_sq
    # I + a K + b K^2, with K^2 = v v^T - |v|^2 I
    xy, xz, yz = b * x * y, b * x * z, b * y * z
    return np.array([
        [1.0 - b * (y * y + z * z), xy - a * z, xz + a * y],
        [xy + a * z, 1.0 - b * (x * x + z * z), yz - a * x],
        [xz - a * y, yz + a * x, 1.0 - b * (x * x + y * y)],
    ])


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix, angle in [0, pi]: ``[..., 3, 3] -> [..., 3]``."""
    R = np.asarray(R, dtype=float)
    batch = R.shape[:-2]
    R = R.reshape(-1, 3, 3)
    # vee(R - R^T) / 2 = sin(theta) * axis
    sin_axis = 0.5 * np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], -1)
    sin_theta = np.linalg.norm(sin_axis, axis=-1)
    cos_theta = 0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0)
    theta = np.arctan2(sin_theta, cos_theta)
    small = theta < _TAYLOR_ANGLE
    factor = np.where(small, 1.0 + theta**2 / 6.0, theta / np.where(small, 1.0, sin_theta))
    rotvec = sin_axis * factor[:, None]
    near_pi = cos_theta < -0.9
    if np.any(near_pi):
        # sin(theta) is tiny near pi: read the axis off the symmetric part, (R + R^T)/2 - cos I ∝ a a^T
        sym = 0.5 * (R[near_pi] + np.swapaxes(R[near_pi], 1, 2))
        outer = sym - cos_theta[near_pi, None, None] * np.eye(3)
        column = np.argmax(np.diagonal(outer, axis1=1, axis2=2), axis=1)
        axis = np.take_along_axis(outer, column[:, None, None], axis=2)[:, :, 0]
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        sign = np.where(np.sum(axis * sin_axis[near_pi], axis=-1) < 0.0, -1.0, 1.0)
        rotvec[near_pi] = axis * (sign * theta[near_pi])[:, None]
    return rotvec.reshape(*batch, 3)


def rotation_angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Angle of the rotation ``R_a^T R_b`` taking one rotation to the other, degrees: ``[...]``."""
    relative = np.swapaxes(np.asarray(R_a, dtype=float), -1, -2) @ np.asarray(R_b, dtype=float)
    return np.degrees(np.linalg.norm(so3_log(relative), axis=-1))


def nearest_rotation(M: np.ndarray) -> np.ndarray:
    """The rotation closest to ``M [..., 3, 3]`` in the Frobenius norm (``U V^T`` of its SVD, det
    +1): stops rounding errors from growing along chains of composed transforms."""
    U, _, Vt = np.linalg.svd(np.asarray(M, dtype=float))
    signs = np.ones(U.shape[:-1])
    signs[..., 2] = np.sign(np.linalg.det(U @ Vt))
    return (U * signs[..., None, :]) @ Vt


def make_transform(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """4x4 homogeneous transform ``[R | t]`` from ``R [..., 3, 3]`` and ``t [..., 3]``."""
    R = np.asarray(R, dtype=float)
    t = np.asarray(t, dtype=float)
    T = np.zeros(np.broadcast_shapes(R.shape[:-2], t.shape[:-1]) + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def invert_transform(T_a_b: np.ndarray) -> np.ndarray:
    """``T_b_a`` from ``T_a_b`` ``[..., 4, 4]``, using the rotation's transpose."""
    T_a_b = np.asarray(T_a_b, dtype=float)
    R_b_a = np.swapaxes(T_a_b[..., :3, :3], -1, -2)
    return make_transform(R_b_a, -np.einsum("...ij,...j->...i", R_b_a, T_a_b[..., :3, 3]))


def compose(T_a_b: np.ndarray, T_b_c: np.ndarray) -> np.ndarray:
    """``T_a_c = T_a_b @ T_b_c`` for ``[..., 4, 4]`` transforms."""
    return np.asarray(T_a_b, dtype=float) @ np.asarray(T_b_c, dtype=float)


def relative_transform(T_a_b: np.ndarray, T_a_c: np.ndarray) -> np.ndarray:
    """``T_b_c = inv(T_a_b) @ T_a_c`` for ``[..., 4, 4]`` transforms: frame ``c`` seen from frame ``b``,
    e.g. a pose-graph edge ``T_kf_frame`` from two ``T_world_cam``."""
    return compose(invert_transform(T_a_b), T_a_c)


def transform_points(T_a_b: np.ndarray, points_b: np.ndarray) -> np.ndarray:
    """Points in frame ``a`` from points in frame ``b``: ``T_a_b [..., 4, 4]``, ``points_b [..., N, 3]``."""
    T_a_b = np.asarray(T_a_b, dtype=float)
    points_b = np.asarray(points_b, dtype=float)
    return points_b @ np.swapaxes(T_a_b[..., :3, :3], -1, -2) + T_a_b[..., None, :3, 3]


def kabsch_rotation(src: np.ndarray, dst: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Rotation ``R`` minimising ``sum_i w_i |dst_i - R src_i|^2`` (about the origin, no centring).

    ``src``, ``dst``: ``[..., N, 3]``; ``weights``: ``[..., N]`` or None. Returns ``[..., 3, 3]``, a proper
    rotation (det +1). Centre point sets first to fit a rigid motion; bearings need no centring.
    """
    src = np.asarray(src, dtype=float)
    dst = np.asarray(dst, dtype=float)
    if weights is not None:
        dst = dst * np.asarray(weights, dtype=float)[..., None]
    return nearest_rotation(np.swapaxes(dst, -1, -2) @ src)  # of sum_i dst_i src_i^T


def blend_poses(T_a: np.ndarray, T_b: np.ndarray, weight: float) -> np.ndarray:
    """Pose between two 4x4 poses of one frame: rotation along the geodesic from T_a to T_b,
    translation linear; weight 0 gives T_a, 1 gives T_b."""
    blended = np.eye(4)
    blended[:3, :3] = T_a[:3, :3] @ so3_exp(weight * so3_log(T_a[:3, :3].T @ T_b[:3, :3]))
    blended[:3, 3] = (1.0 - weight) * T_a[:3, 3] + weight * T_b[:3, 3]
    return blended
