"""Helpers for unit vectors on the sphere: bearings, their angles and tangent planes.

Bearings are unit 3-vectors in a camera frame (docs/ARCHITECTURE.md); nothing here assumes they lie
in front of the image plane, so rays beyond 90 deg from the optical axis are handled like any other.
"""

from __future__ import annotations

import numpy as np

from semvo.geometry._linalg import cross


def normalize(vectors: np.ndarray) -> np.ndarray:
    """Unit vectors along ``vectors [..., 3]`` (zero vectors become NaN)."""
    vectors = np.asarray(vectors, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return vectors / np.linalg.norm(vectors, axis=-1, keepdims=True)


def angle_between_rad(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in radians, in [0, pi], between vectors ``a`` and ``b`` ``[..., 3]`` (atan2, exact near 0)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return np.arctan2(np.linalg.norm(cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def angle_between_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`angle_between_rad` in degrees, in [0, 180]: ``[..., 3]`` vectors -> ``[...]``."""
    return np.degrees(angle_between_rad(a, b))


def tangent_basis(unit: np.ndarray) -> np.ndarray:
    """Two orthonormal vectors spanning the plane perpendicular to ``unit [..., 3]``: ``[..., 2, 3]``.

    Row 0 and row 1 with ``unit`` form a right-handed frame; the basis is a smooth function of ``unit``
    away from the switch between the two helper axes, and deterministic everywhere.
    """
    unit = np.asarray(unit, dtype=float)
    helper = np.zeros_like(unit)
    use_x = np.abs(unit[..., 0]) < 0.9
    helper[..., 0] = use_x
    helper[..., 1] = ~use_x
    first = normalize(cross(helper, unit))
    second = cross(unit, first)
    return np.stack([first, second], axis=-2)


def check_bearing_pairs(
    bearings_cam1: np.ndarray, bearings_cam2: np.ndarray, min_count: int
) -> tuple[np.ndarray, np.ndarray]:
    """Validate two finite, non-zero ``[N, 3]`` bearing arrays, ``N >= min_count``; return them normalised."""
    b1 = np.asarray(bearings_cam1, dtype=float)
    b2 = np.asarray(bearings_cam2, dtype=float)
    if b1.ndim != 2 or b1.shape[1] != 3 or b1.shape != b2.shape:
        raise ValueError(f"bearings must be two [N, 3] arrays of the same shape, got {b1.shape}, {b2.shape}")
    if len(b1) < min_count:
        raise ValueError(f"need at least {min_count} correspondences, got {len(b1)}")
    b1, b2 = normalize(b1), normalize(b2)
    if not (np.all(np.isfinite(b1)) and np.all(np.isfinite(b2))):
        raise ValueError("bearings must be finite and non-zero")
    return b1, b2
