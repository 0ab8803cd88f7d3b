"""Sliding-window bundle adjustment of keyframes on bearing measurements (gtsam, C++ factors).

Each observation is a unit bearing in the camera frame (docs/ARCHITECTURE.md: x columns, y rows,
z the optical axis). It becomes a ``gtsam.BearingFactor3D(X(kf), L(lm), Unit3(bearing_cam))``, whose
prediction is ``T_seg_cam.bearing(point_seg)``: the direction of the point in the camera
frame when the pose variable is ``T_seg_cam``. The residual is the 2-vector of Unit3 local
coordinates, whose norm is the angle between measured and predicted rays, so one code path
serves rays at any angle from the axis, including behind the image plane (PAL rays reach
~117 deg), and the robust threshold and sigma are plain angles in radians.

Gauge and scale (monocular). Bearings are invariant under any similarity transform of the whole
window, a 7-DoF freedom (rotation, translation, scale) that the problem must remove:

- A fixed keyframe removes rotation and translation, but NOT scale: scaling every free pose
  centre and every point about the fixed camera's centre leaves all bearings (including the
  fixed camera's own) unchanged, whatever landmarks the keyframes share.
- Scale is held by any one of: a second fixed keyframe with a different centre (the usual
  sliding window: the two oldest keyframes fixed; also the initial pair, both fixed); a used
  fixed landmark (a point triangulated earlier and held constant, e.g. seen by keyframes that
  left the window); or ``scale_pair``, a tight range factor that keeps the distance between two
  keyframes at its initial value (lets the second pose of the initial pair move on a sphere).

:func:`optimize_window` refuses (``ValueError``) a problem whose gauge is not held this way.
A fixed keyframe in ``linearized_keyframes`` counts as fixed: its observations become linear
priors on their landmarks, which hold the landmarks, and through them the window's scale.

Landmarks. A free landmark is optimised when it is seen from at least 2 distinct keyframes of
the window; a landmark seen from fewer is left out (its observations do not enter the graph and
its point is returned unchanged). Landmarks in ``fixed_landmarks`` are constants: each of their
observations from a free keyframe constrains that keyframe's pose. A free keyframe with no used
observation is returned unchanged. Depth-degenerate landmarks (zero baseline) do not fail: the
Levenberg-Marquardt damping keeps them near their initial guess.
Fixed keyframes and landmarks get a prior of sigma 1e-8 (rad, m) rather than a
``NonlinearEquality``: a hard constraint sends gtsam's elimination down its QR path, about 3x
slower, while the tight prior moves them by ~1e-12. They are returned bit-for-bit unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import gtsam
import numpy as np
from gtsam.symbol_shorthand import L, X

from semvo.backend._pose import angular_errors, from_pose3, to_pose3
from semvo.geometry import tangent_basis

_FIXED_SIGMA = 1e-8  # prior sigma (rad and m) holding fixed keyframes and landmarks in place


class RobustKernel(Enum):
    """M-estimator applied to each bearing residual."""

    HUBER = "huber"
    CAUCHY = "cauchy"
    NONE = "none"


@dataclass(frozen=True)
class WindowConfig:
    """Settings of the window bundle adjustment."""

    bearing_sigma_rad: float = float(np.deg2rad(0.1))
    """Standard deviation of one bearing measurement, per tangent axis, in radians."""
    robust_kernel: RobustKernel = RobustKernel.CAUCHY
    """M-estimator on each bearing residual (``NONE``: plain least squares). Cauchy, which
    down-weights gross outliers towards zero, is ~7x more accurate than Huber with 10% outliers."""
    robust_threshold_rad: float = float(np.deg2rad(0.5))
    """Angle (rad) where the kernel leaves the quadratic; gtsam gets ``k = this / bearing_sigma_rad``."""
    max_iterations: int = 7
    """Levenberg-Marquardt iteration cap (on simulated robot runs 7 gave the ATE of 10, and a
    quarter of the windows stopped at 10 in the slow tail of the robust reweighting)."""
    relative_error_tol: float = 1e-3
    """Stop when the graph error decreases by less than this fraction in an iteration. The error of
    gross outliers is nearly constant under Cauchy, so poses converge long before 1e-5 is met."""
    outlier_threshold_deg: float = 1.0
    """Observations whose angular error after optimisation exceeds this (deg) are flagged outliers."""
    scale_sigma_m: float = 1e-4
    """Standard deviation (m, in the window's units) of the ``scale_pair`` range factor."""

    def __post_init__(self) -> None:
        if not isinstance(self.robust_kernel, RobustKernel):
            raise ValueError(f"robust_kernel must be a RobustKernel, got {self.robust_kernel!r}")
        for name in ("bearing_sigma_rad", "robust_threshold_rad", "outlier_threshold_deg", "scale_sigma_m"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.max_iterations < 1:
            raise ValueError(f"max_iterations must be >= 1, got {self.max_iterations}")
        if not self.relative_error_tol >= 0.0:
            raise ValueError(f"relative_error_tol must be >= 0, got {self.relative_error_tol}")


@dataclass
class WindowProblem:
    """A window of keyframes, landmarks and bearing observations, with initial guesses."""

    poses_T_seg_cam: dict[int, np.ndarray]
    """Keyframe id -> 4x4 initial ``T_seg_cam``: the pose in the frame the window is solved in
    (the odometry's segment frame; maps camera coordinates to it)."""
    fixed_keyframes: set[int]
    """Keyframe ids held constant (gauge); see the module docstring for what holds the scale."""
    points_seg: dict[int, np.ndarray]
    """Landmark id -> ``[3]`` initial position in the same frame."""
    observations: list[tuple[int, int, np.ndarray]]
    """``(keyframe id, landmark id, unit bearing_cam [3])`` per measurement."""
    fixed_landmarks: set[int] = field(default_factory=set)
    """Landmark ids held constant (e.g. triangulated earlier); they also hold the scale."""
    scale_pair: tuple[int, int] | None = None
    """Two keyframe ids whose distance is kept at its initial value by a tight range factor."""
    linearized_keyframes: set[int] = field(default_factory=set)
    """Fixed keyframe ids whose observations enter as Gaussian priors on their landmarks,
    linearized once at the initial points (robust weights included), instead of bearing factors
    on a pose variable: the keyframe then is no variable of the elimination, which makes old
    keyframes that only anchor the window's landmarks cheap (about half the solve time with 8
    of them beside 6 window keyframes). Meant for keyframes whose landmarks are already refined,
    so that the points move little during the optimisation."""


@dataclass
class WindowResult:
    """Optimised window; the input's ids, in numpy."""

    poses_T_seg_cam: dict[int, np.ndarray]
    """Keyframe id -> optimised 4x4 ``T_seg_cam`` (fixed keyframes: the input, unchanged)."""
    points_seg: dict[int, np.ndarray]
    """Landmark id -> optimised ``[3]`` point, segment frame (fixed or left-out landmarks unchanged)."""
    outlier_observations: np.ndarray
    """bool ``[len(observations)]``: angular error after optimisation > ``outlier_threshold_deg``
    (observations left out are measured against the returned, unchanged point)."""
    angular_errors_rad: np.ndarray
    """float ``[len(observations)]``: angle between measured and predicted bearing, after."""
    used_observations: np.ndarray
    """bool ``[len(observations)]``: the observation entered the graph."""
    initial_error: float
    """gtsam graph error (0.5 * sum of robust whitened squared residuals) before."""
    final_error: float
    """The same after optimisation."""
    iterations: int
    """Levenberg-Marquardt iterations run."""
    ok: bool = True
    """False when gtsam could not solve the system; poses and points are then the input."""
    message: str = ""
    """Why ``ok`` is False."""


@dataclass(frozen=True)
class _Arrays:
    kf: np.ndarray  # int [N] keyframe id per observation
    lm: np.ndarray  # int [N] landmark id per observation
    bearings: np.ndarray  # float [N, 3] unit bearings, camera frame


def _observation_arrays(problem: WindowProblem) -> _Arrays:
    n = len(problem.observations)
    kf = np.fromiter((o[0] for o in problem.observations), dtype=np.int64, count=n)
    lm = np.fromiter((o[1] for o in problem.observations), dtype=np.int64, count=n)
    bearings = np.array([o[2] for o in problem.observations], dtype=float).reshape(n, 3)
    missing_kf = set(kf.tolist()) - problem.poses_T_seg_cam.keys()
    if missing_kf:
        raise ValueError(f"observations name keyframes without a pose: {sorted(missing_kf)[:5]}")
    missing_lm = set(lm.tolist()) - problem.points_seg.keys()
    if missing_lm:
        raise ValueError(f"observations name landmarks without a point: {sorted(missing_lm)[:5]}")
    norms = np.linalg.norm(bearings, axis=1)
    if not np.all(np.isfinite(bearings)) or np.any(np.abs(norms - 1.0) > 1e-6):
        raise ValueError("bearings must be finite unit 3-vectors")
    return _Arrays(kf, lm, bearings / norms[:, None] if n else bearings)


def _used_observations(problem: WindowProblem, obs: _Arrays) -> np.ndarray:
    """bool [N]: free landmarks seen from >= 2 keyframes, or fixed landmarks seen by a free keyframe."""
    pairs = np.unique(np.stack([obs.lm, obs.kf], axis=1), axis=0) if len(obs.lm) else np.zeros((0, 2), int)
    lm_ids, views = np.unique(pairs[:, 0], return_counts=True)
    multi_view = np.isin(obs.lm, lm_ids[views >= 2])
    fixed_lm, fixed_kf = _in(obs.lm, problem.fixed_landmarks), _in(obs.kf, problem.fixed_keyframes)
    return (fixed_lm & ~fixed_kf) | (~fixed_lm & multi_view)


def _in(ids: np.ndarray, id_set: set[int]) -> np.ndarray:
    """bool [N]: which of the int ids [N] are in the set."""
    return np.isin(ids, np.fromiter(id_set, np.int64, len(id_set)))


def _check_gauge(problem: WindowProblem, obs: _Arrays, used: np.ndarray) -> None:
    """Raise ``ValueError`` unless rotation, translation and scale are all held (module docstring)."""
    unknown = (problem.fixed_keyframes - problem.poses_T_seg_cam.keys()) | (
        problem.fixed_landmarks - problem.points_seg.keys()
    )
    if unknown:
        raise ValueError(f"fixed ids without an initial value: {sorted(unknown)[:5]}")
    if not problem.linearized_keyframes <= problem.fixed_keyframes:
        raise ValueError(
            "linearized_keyframes must be fixed keyframes, not: "
            f"{sorted(problem.linearized_keyframes - problem.fixed_keyframes)[:5]}"
        )
    n_fixed_points = len(set(obs.lm[used].tolist()) & problem.fixed_landmarks)
    if problem.scale_pair is not None and not set(problem.scale_pair) <= problem.poses_T_seg_cam.keys():
        raise ValueError(f"scale_pair {problem.scale_pair} names a keyframe without a pose")
    n_fixed_kf = len(problem.fixed_keyframes)
    if n_fixed_kf >= 2 or n_fixed_points >= 3:
        return
    if n_fixed_kf == 1 and (n_fixed_points >= 1 or problem.scale_pair is not None):
        return
    raise ValueError(
        "window gauge not held: fix two keyframes, or one keyframe plus a used fixed landmark or a "
        f"scale_pair (got {n_fixed_kf} fixed keyframes, {n_fixed_points} used fixed landmarks)"
    )


def _noise_model(config: WindowConfig) -> gtsam.noiseModel.Base:
    base = gtsam.noiseModel.Isotropic.Sigma(2, config.bearing_sigma_rad)
    k = config.robust_threshold_rad / config.bearing_sigma_rad
    if config.robust_kernel is RobustKernel.HUBER:
        return gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(k), base)
    if config.robust_kernel is RobustKernel.CAUCHY:
        return gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Cauchy.Create(k), base)
    return base


def _robust_weights(whitened_norm: np.ndarray, config: WindowConfig) -> np.ndarray:
    """gtsam's M-estimator weight w(r) of each whitened residual norm r (IRLS: r^2 -> w r^2)."""
    k = config.robust_threshold_rad / config.bearing_sigma_rad
    if config.robust_kernel is RobustKernel.HUBER:
        return np.where(whitened_norm <= k, 1.0, k / np.maximum(whitened_norm, 1e-300))
    if config.robust_kernel is RobustKernel.CAUCHY:
        return 1.0 / (1.0 + (whitened_norm / k) ** 2)
    return np.ones_like(whitened_norm)


def _linearized_priors(
    problem: WindowProblem, obs: _Arrays, rows: np.ndarray, config: WindowConfig
) -> list[gtsam.LinearContainerFactor]:
    """One linear factor per landmark from its observations `rows` by fixed keyframes.

    The residual of one observation is the measured bearing's tangent-plane components of the
    predicted direction d = R^T (p - c) / |p - c| (to first order the 2-vector of angles that
    BearingFactor3D uses), whitened by the bearing sigma and weighted as gtsam's robust noise
    model would at the initial points; its Jacobian in the point is B (I - d d^T) R^T / |p - c|.
    """
    if len(rows) == 0:
        return []
    T = _gather(problem.poses_T_seg_cam, obs.kf[rows])
    points = _gather(problem.points_seg, obs.lm[rows]).reshape(-1, 3)
    q = np.einsum("nji,nj->ni", T[:, :3, :3], points - T[:, :3, 3])  # point in the camera frame
    distance = np.linalg.norm(q, axis=1)
    d = q / distance[:, None]
    basis = tangent_basis(obs.bearings[rows])  # [n, 2, 3]
    residual = np.einsum("nkj,nj->nk", basis, d) / config.bearing_sigma_rad
    projector = np.eye(3) - d[:, :, None] * d[:, None, :]
    jacobian = basis @ projector @ np.swapaxes(T[:, :3, :3], 1, 2) / distance[:, None, None]
    jacobian /= config.bearing_sigma_rad
    whitened_norm = np.linalg.norm(residual, axis=1)
    root_weight = np.sqrt(_robust_weights(whitened_norm, config))
    residual *= root_weight[:, None]
    jacobian *= root_weight[:, None, None]
    # Beyond the kernel's knee the point is not yet where the keyframe sees it (e.g. a landmark
    # just triangulated): a linearization there would hold it in the wrong place, so leave it out.
    trusted = np.flatnonzero(whitened_norm * config.bearing_sigma_rad <= config.robust_threshold_rad)
    order = trusted[np.argsort(obs.lm[rows][trusted], kind="stable")]
    landmarks, starts = np.unique(obs.lm[rows][order], return_index=True)
    factors = []
    for lm_id, group in zip(landmarks.tolist(), np.split(order, starts[1:]), strict=True):
        A = jacobian[group].reshape(-1, 3)
        b = -residual[group].reshape(-1)
        linear = gtsam.JacobianFactor(L(lm_id), A, b, gtsam.noiseModel.Unit.Create(len(b)))
        point = gtsam.Values()
        point.insert(L(lm_id), np.asarray(problem.points_seg[lm_id], dtype=float).reshape(3))
        factors.append(gtsam.LinearContainerFactor(linear, point))
    return factors


def _build_graph(
    problem: WindowProblem, obs: _Arrays, used: np.ndarray, config: WindowConfig
) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values, gtsam.Ordering]:
    """Factors, initial values and a Schur ordering (landmarks first, then poses)."""
    graph = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    linearized = used & _in(obs.kf, problem.linearized_keyframes) & ~_in(obs.lm, problem.fixed_landmarks)
    used = used & ~linearized
    kf_used = set(obs.kf[used].tolist())
    fixed_pose = gtsam.noiseModel.Isotropic.Sigma(6, _FIXED_SIGMA)
    fixed_point = gtsam.noiseModel.Isotropic.Sigma(3, _FIXED_SIGMA)
    values_kf = kf_used | (problem.fixed_keyframes - problem.linearized_keyframes)
    for kf_id in sorted(values_kf):
        pose = to_pose3(problem.poses_T_seg_cam[kf_id], f"keyframe {kf_id}")
        values.insert(X(kf_id), pose)
        if kf_id in problem.fixed_keyframes:
            graph.add(gtsam.PriorFactorPose3(X(kf_id), pose, fixed_pose))
    ordering = gtsam.Ordering()
    for factor in _linearized_priors(problem, obs, np.flatnonzero(linearized), config):
        graph.add(factor)
    for lm_id in sorted(set(obs.lm[used | linearized].tolist())):
        ordering.push_back(L(lm_id))
        point = np.asarray(problem.points_seg[lm_id], dtype=float).reshape(3)
        values.insert(L(lm_id), point)
        if lm_id in problem.fixed_landmarks:
            graph.add(gtsam.PriorFactorPoint3(L(lm_id), point, fixed_point))
    noise = _noise_model(config)
    add, factor, unit = graph.add, gtsam.BearingFactor3D, gtsam.Unit3
    pose_keys, point_keys = (_keys(symbol, ids[used]).tolist() for symbol, ids in ((X, obs.kf), (L, obs.lm)))
    for pose_key, point_key, bearing in zip(pose_keys, point_keys, obs.bearings[used], strict=True):
        add(factor(pose_key, point_key, unit(bearing), noise))
    pair = problem.scale_pair
    if pair is not None and not set(pair) <= problem.fixed_keyframes and set(pair) <= values_kf:
        a, b = (to_pose3(problem.poses_T_seg_cam[k]) for k in pair)
        distance = float(np.linalg.norm(a.translation() - b.translation()))
        if distance <= 0.0:
            raise ValueError(f"scale_pair {pair}: the two keyframes coincide")
        range_noise = gtsam.noiseModel.Isotropic.Sigma(1, config.scale_sigma_m)
        graph.add(gtsam.RangeFactorPose3(X(pair[0]), X(pair[1]), distance, range_noise))
    for kf_id in sorted(values_kf):
        ordering.push_back(X(kf_id))
    return graph, values, ordering


def _keys(symbol, ids: np.ndarray) -> np.ndarray:
    """gtsam keys ``symbol(i)`` (``X`` or ``L``) of int ids [N], computed at once: uint64 [N]."""
    base = symbol(0)
    if len(ids) and (ids.min() < 0 or symbol(int(ids.max())) != base + int(ids.max())):
        raise ValueError("ids must be non-negative and fit in a gtsam symbol's index")
    return np.uint64(base) + ids.astype(np.uint64)


def _angular_errors(obs: _Arrays, poses: dict[int, np.ndarray], points: dict[int, np.ndarray]) -> np.ndarray:
    """Angle (rad) between each measured bearing and the direction of its point, ``[N]``."""
    if len(obs.kf) == 0:
        return np.zeros(0)
    T = _gather(poses, obs.kf)
    p = _gather(points, obs.lm)
    return angular_errors(T[:, :3, :3], T[:, :3, 3], p, obs.bearings)


def _gather(arrays: dict[int, np.ndarray], ids: np.ndarray) -> np.ndarray:
    """np.stack([arrays[i] for i in ids]) for non-empty ids, stacking each distinct id once."""
    distinct, index = np.unique(ids, return_inverse=True)
    return np.stack([np.asarray(arrays[i], dtype=float) for i in distinct.tolist()])[index.reshape(-1)]


def _unchanged(
    problem: WindowProblem, obs: _Arrays, used: np.ndarray, config: WindowConfig, error: float, message: str
) -> WindowResult:
    """The input as a failed result (``ok=False``)."""
    poses = {k: np.array(v, dtype=float) for k, v in problem.poses_T_seg_cam.items()}
    points = {k: np.array(v, dtype=float).reshape(3) for k, v in problem.points_seg.items()}
    errors = _angular_errors(obs, poses, points)
    return WindowResult(
        poses_T_seg_cam=poses,
        points_seg=points,
        outlier_observations=errors > np.deg2rad(config.outlier_threshold_deg),
        angular_errors_rad=errors,
        used_observations=used,
        initial_error=error,
        final_error=error,
        iterations=0,
        ok=False,
        message=message,
    )


def optimize_window(problem: WindowProblem, config: WindowConfig | None = None) -> WindowResult:
    """Refine the window's free keyframe poses and landmarks by robust bearing bundle adjustment.

    Raises ``ValueError`` on malformed input (unknown ids, non-unit bearings, gauge not held).
    A system gtsam cannot solve (indeterminant, non-finite result) gives ``ok=False`` and the
    input unchanged.
    """
    config = config or WindowConfig()
    obs = _observation_arrays(problem)
    used = _used_observations(problem, obs)
    _check_gauge(problem, obs, used)
    graph, values, ordering = _build_graph(problem, obs, used, config)
    initial_error = float(graph.error(values))
    if not np.isfinite(initial_error):
        return _unchanged(problem, obs, used, config, initial_error, "initial error is not finite")
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(config.max_iterations)
    params.setRelativeErrorTol(config.relative_error_tol)
    params.setOrdering(ordering)
    try:
        optimizer = gtsam.LevenbergMarquardtOptimizer(graph, values, params)
        estimate = optimizer.optimize()
    except RuntimeError as exc:  # gtsam's IndeterminantLinearSystemException arrives as RuntimeError
        if "ndetermina" not in str(exc):  # "Indeterminant" / "Indeterminate" across gtsam versions
            raise
        return _unchanged(problem, obs, used, config, initial_error, f"gtsam: {exc}")
    final_error = float(graph.error(estimate))
    poses = {k: np.array(v, dtype=float) for k, v in problem.poses_T_seg_cam.items()}
    points = {k: np.array(v, dtype=float).reshape(3) for k, v in problem.points_seg.items()}
    for kf_id in set(obs.kf[used].tolist()) - problem.fixed_keyframes:
        poses[kf_id] = from_pose3(estimate.atPose3(X(kf_id)))
    for lm_id in set(obs.lm[used].tolist()) - problem.fixed_landmarks:
        points[lm_id] = np.array(estimate.atPoint3(L(lm_id)), dtype=float)
    if not np.isfinite(final_error) or not all(np.all(np.isfinite(T)) for T in poses.values()):
        return _unchanged(problem, obs, used, config, initial_error, "optimisation diverged (non-finite)")
    errors = _angular_errors(obs, poses, points)
    return WindowResult(
        poses_T_seg_cam=poses,
        points_seg=points,
        outlier_observations=errors > np.deg2rad(config.outlier_threshold_deg),
        angular_errors_rad=errors,
        used_observations=used,
        initial_error=initial_error,
        final_error=final_error,
        iterations=int(optimizer.iterations()),
    )
