"""gtsam back-end: sliding-window bearing bundle adjustment and the keyframe pose graph.

Plain numpy in and out (4x4 ``T_world_cam``, ``[3]`` points, unit bearings in the camera frame);
no gtsam type reaches a caller.
"""

from semvo.backend.pose_graph import PoseGraph, PoseGraphConfig
from semvo.backend.window import RobustKernel, WindowConfig, WindowProblem, WindowResult, optimize_window

__all__ = [
    "PoseGraph",
    "PoseGraphConfig",
    "RobustKernel",
    "WindowConfig",
    "WindowProblem",
    "WindowResult",
    "optimize_window",
]
