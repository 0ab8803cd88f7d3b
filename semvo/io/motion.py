"""Motion masks (`motion/<stem>.png`, the simulator's ground truth of motion): uint8 single-channel
PNGs, the image's size, 255 where a pixel sees an agent that moves in that frame, 0 elsewhere
(parked cars and standing people are 0). What dynamic-object methods are scored against."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from semvo.errors import SequenceError
from semvo.io.images import LABEL_PNG_PARAMS, _read_single_channel
from semvo.io.sequence import Sequence

MOTION_DIR = "motion"
MOVING = 255


def write_motion_mask(path: str | Path, moving: np.ndarray) -> None:
    """Write a bool [H, W] mask (True = sees a moving agent) as 0 / 255 PNG."""
    if moving.dtype != bool or moving.ndim != 2:
        raise ValueError("a motion mask must be a bool [H, W] array")
    if not cv2.imwrite(str(path), moving.astype(np.uint8) * MOVING, LABEL_PNG_PARAMS):
        raise SequenceError(f"{path}: cannot write the motion mask")


def read_motion_mask(path: str | Path, expected_hw: tuple[int, int] | None = None) -> np.ndarray:
    """A motion mask as bool [H, W] (nonzero = moving); errors name the file."""
    data = _read_single_channel(path, np.uint8, expected_hw, "motion mask", "uint8 single-channel PNG")
    return data > 0


@dataclass(frozen=True)
class MovingShare:
    """How much of the camera's valid pixels see moving agents, over a sequence's frames."""

    frames: int
    mean: float
    """mean over the frames of each frame's moving share, 0..1"""
    p10: float
    """10th percentile of the frames' shares"""
    max: float


def moving_share(sequence: Sequence) -> MovingShare | None:
    """The moving share of `sequence`'s motion/ masks over the camera's valid pixels, or None when
    it has no motion/ folder. Raises SequenceError for a missing or malformed mask."""
    folder = sequence.path / MOTION_DIR
    if not folder.is_dir():
        return None
    camera = sequence.camera
    valid = camera.valid_mask()
    size = (camera.height, camera.width)
    shares = np.array([read_motion_mask(folder / f"{path.stem}.png", size)[valid].mean()
                       for path in sequence.image_paths])
    return MovingShare(len(shares), float(shares.mean()), float(np.percentile(shares, 10)),
                       float(shares.max()))
