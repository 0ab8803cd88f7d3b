"""The odometry: the facade `Odometry.step` and the units it calls (see `odometry.py`).

`state` holds the data types, `map` the segments, keyframes and landmarks, `motion` the motion
prior, `initializer` the two-view start, `tracking` the frame-to-map pose, `keyframes` the
keyframe schedule, `adjuster` the bundle adjustments and re-posing, `refind` the search for lost
landmarks.
"""

from semvo.odometry.adjuster import window_problem
from semvo.odometry.odometry import Odometry, scaled_detector
from semvo.odometry.state import FrameInfo, FrameStats, OdometryResult, TrackState

__all__ = [
    "FrameInfo",
    "FrameStats",
    "Odometry",
    "OdometryResult",
    "TrackState",
    "scaled_detector",
    "window_problem",
]
