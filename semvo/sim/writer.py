"""Writing a simulated run in semvo's sequence format (sequences/README.md), frame by frame.

`SequenceWriter` writes calib.yaml and meta.yaml first and then appends one times.txt and one
groundtruth.txt line per frame, flushed, once that frame's files are on disk (`write_frame_files`,
which may run in another process). `discard_frames_from` (semvo.io.images) removes the files of
frames that never got their lines (an interrupted run), so what remains is a valid, shorter
sequence.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import yaml

from eval.trajectory_io import format_tum_line
from semvo.camera import Camera, Panorama, save_calibration
from semvo.classes import ClassTable
from semvo.io.images import JPEG_QUALITY, discard_frames_from, frame_write_params, write_depth, write_labels
from semvo.io.motion import MOTION_DIR, write_motion_mask
from semvo.io.output import make_folder


def write_rgb(path: Path, image: np.ndarray, jpeg_quality: int = JPEG_QUALITY) -> None:
    """An RGB uint8 image as JPEG (of `jpeg_quality`) or PNG, by the suffix of `path`."""
    bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    if not cv2.imwrite(str(path), bgr, frame_write_params(path, jpeg_quality)):
        raise OSError(f"{path}: cannot write the image")


def frame_stem(index: int) -> str:
    return f"{index:06d}"


def write_frame_files(out_dir: Path, index: int, image: np.ndarray, labels: np.ndarray, moving: np.ndarray,
                      depth_m: np.ndarray | None, image_format: str, panorama: Panorama | None,
                      jpeg_quality: int = JPEG_QUALITY) -> None:
    """Frame `index`'s image, annular labels, motion mask (`moving` bool [H, W]), depth (if
    given) and panoramas (if `panorama`)."""
    stem = frame_stem(index)
    write_rgb(out_dir / "images" / f"{stem}.{image_format}", image, jpeg_quality)
    write_labels(out_dir / "semantics" / f"{stem}.png", labels)
    write_motion_mask(out_dir / MOTION_DIR / f"{stem}.png", moving)
    if depth_m is not None:
        write_depth(out_dir / "depth" / f"{stem}.png", depth_m)
    if panorama is not None:
        write_rgb(out_dir / "panoramas" / f"{stem}.png", panorama.unfold(image))
        write_labels(out_dir / "panorama_labels" / f"{stem}.png", panorama.unfold_labels(labels))


class SequenceWriter:
    """The sequence folder's metadata and per-frame lines. Use as a context manager.

    Args:
        out_dir: the sequence folder (created; the caller checks it is new or empty).
        camera: written as calib.yaml.
        name, description, rate_hz: meta.yaml entries (the class table is added).
        depth, panoramas: create depth/ and panoramas/ + panorama_labels/.
    """

    def __init__(self, out_dir: Path, camera: Camera, name: str, description: str, rate_hz: float,
                 depth: bool = True, panoramas: bool = False):
        self.out_dir = Path(out_dir)
        folders = ["images", "semantics", MOTION_DIR] + (["depth"] if depth else [])
        folders += ["panoramas", "panorama_labels"] if panoramas else []
        for folder in folders:
            make_folder(self.out_dir / folder)
        save_calibration(camera, self.out_dir / "calib.yaml")
        classes = [{"id": c.id, "name": c.name, "color": list(c.color), "dynamic": c.dynamic}
                   for c in ClassTable.load().classes]
        meta = {"name": name, "rate_hz": float(rate_hz), "description": description, "classes": classes}
        text = yaml.safe_dump(meta, sort_keys=False, default_flow_style=None)
        (self.out_dir / "meta.yaml").write_text(text)
        self._times = open(self.out_dir / "times.txt", "w")
        self._groundtruth = open(self.out_dir / "groundtruth.txt", "w")
        self.frames_written = 0

    def __enter__(self) -> SequenceWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def append(self, t: float, T_world_cam: np.ndarray) -> None:
        """Record the next frame (its files are written): times.txt and groundtruth.txt lines."""
        self._times.write(f"{float(t)!r}\n")
        self._groundtruth.write(format_tum_line(t, T_world_cam) + "\n")
        self._times.flush()
        self._groundtruth.flush()
        self.frames_written += 1

    def close(self) -> None:
        self._times.close()
        self._groundtruth.close()
        discard_frames_from(self.out_dir, self.frames_written)
