"""Multi-view geometry on bearings: SE(3) / Sim(3) and angle helpers, two-view relative pose,
triangulation, absolute pose.

Conventions (docs/ARCHITECTURE.md): ``T_a_b`` maps frame-``b`` coordinates to frame ``a``; bearings
are unit 3-vectors in the camera frame and may point anywhere on the sphere (rays beyond 90 deg from the
optical axis included), so the same code serves pinhole, fisheye and panoramic annular cameras.
Angles given as parameters are in degrees (``*_deg``); error arrays are in radians (``*_rad``).
Every RANSAC takes ``rng``, a ``numpy.random.Generator`` or a seed, and is deterministic given it.
"""

from semvo.geometry.absolute_pose import AbsolutePoseResult, estimate_absolute_pose, p3p, refine_absolute_pose
from semvo.geometry.essential import (
    EssentialResult,
    decompose_essential,
    epipolar_error_rad,
    essential_from_pose,
    estimate_essential,
    five_point,
    pose_from_essential,
    refine_relative_pose,
)
from semvo.geometry.robust import DEFAULT_RANSAC_OPTIONS, RansacOptions, required_iterations
from semvo.geometry.rotation import RotationResult, parallax_deg, rotation_only
from semvo.geometry.se3 import (
    blend_poses,
    compose,
    invert_transform,
    kabsch_rotation,
    make_transform,
    nearest_rotation,
    relative_transform,
    rotation_angle_deg,
    skew,
    so3_exp,
    so3_log,
    transform_points,
)
from semvo.geometry.sim3 import Sim3
from semvo.geometry.sphere import angle_between_deg, angle_between_rad, normalize, tangent_basis
from semvo.geometry.triangulation import Triangulation, reprojection_error_rad, triangulate

__all__ = [
    "blend_poses",
    "DEFAULT_RANSAC_OPTIONS",
    "AbsolutePoseResult",
    "EssentialResult",
    "RansacOptions",
    "RotationResult",
    "Sim3",
    "Triangulation",
    "angle_between_deg",
    "angle_between_rad",
    "compose",
    "decompose_essential",
    "epipolar_error_rad",
    "essential_from_pose",
    "estimate_absolute_pose",
    "estimate_essential",
    "five_point",
    "invert_transform",
    "kabsch_rotation",
    "make_transform",
    "nearest_rotation",
    "normalize",
    "p3p",
    "parallax_deg",
    "pose_from_essential",
    "refine_absolute_pose",
    "refine_relative_pose",
    "relative_transform",
    "reprojection_error_rad",
    "required_iterations",
    "rotation_angle_deg",
    "rotation_only",
    "skew",
    "so3_exp",
    "so3_log",
    "tangent_basis",
    "transform_points",
    "triangulate",
]
