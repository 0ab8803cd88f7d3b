"""Sequences (folders of frames with calibration, times, ground truth, labels) and trajectories."""

from semvo.io.images import read_depth, read_image, read_labels, write_depth, write_image, write_labels
from semvo.io.sequence import Frame, Sequence
from semvo.io.trajectory import Trajectory, read_trajectory

__all__ = [
    "Frame", "Sequence", "Trajectory", "read_depth", "read_image", "read_labels", "read_trajectory",
    "write_depth", "write_image", "write_labels",
]
