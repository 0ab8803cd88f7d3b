"""Where the annular label maps of a run come from: `--semantics none|gt|files|swaftnet`."""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from semvo.classes import ClassTable
from semvo.config import SemanticsConfig, SemanticsMode
from semvo.errors import SemvoError
from semvo.io import Sequence, read_labels

log = logging.getLogger(__name__)


def label_reader(sequence: Sequence, config: SemanticsConfig) -> Callable[[int], np.ndarray] | None:
    """A function frame index -> annular label map uint8 [H, W] (255 = unknown), or None for `none`.

    gt: the sequence's semantics/ folder; files: `config.semantics_dir`, one PNG per image stem
    (annular label maps, or with `config.labels_unfolded` panoramas, folded back as read);
    swaftnet: the segmentation model (not available yet). Ids the class table does not know
    get one warning.
    """
    mode = config.mode
    if mode is SemanticsMode.NONE:
        return None
    if mode is SemanticsMode.GT:
        if not sequence.has_semantics:
            raise SemvoError(
                f"{sequence.path}: --semantics gt needs a semantics/ folder; this sequence "
                f"has none (use --semantics none, or files with --semantics-dir)"
            )
        return _warning_of_unknown_ids(sequence.read_semantics, sequence.classes, sequence.path / "semantics")
    if mode is SemanticsMode.FILES:
        if not config.semantics_dir:
            raise SemvoError(
                "--semantics files needs --semantics-dir FOLDER (label PNGs named like the images)"
            )
        folder = Path(config.semantics_dir)
        if not folder.is_dir():
            raise SemvoError(f"{folder}: semantics folder not found")
        missing = [p.stem for p in sequence.image_paths if not (folder / f"{p.stem}.png").is_file()]
        if missing:
            raise SemvoError(
                f"{folder}: {len(missing)} of {len(sequence)} frames have no label PNG "
                f"(first missing: {missing[0]}.png)"
            )
        shape = (sequence.camera.height, sequence.camera.width)
        first = folder / f"{sequence.image_paths[0].stem}.png"
        first_shape = None if config.labels_unfolded else read_labels(first).shape
        if first_shape is not None and first_shape != shape:  # said before the run, not in it
            height, width = first_shape
            raise SemvoError(f"{first}: label map is {width}x{height}, the camera is {shape[1]}x{shape[0]}; "
                             "for labels of unfolded panoramas add --labels-unfolded")
        if config.labels_unfolded:
            def read(index: int) -> np.ndarray:
                return _folded(folder / f"{sequence.image_paths[index].stem}.png", sequence.camera)
        else:
            def read(index: int) -> np.ndarray:
                return read_labels(folder / f"{sequence.image_paths[index].stem}.png", shape)
        return _warning_of_unknown_ids(read, sequence.classes, folder)
    raise SemvoError(
        "--semantics swaftnet: the SwaftNet segmentation model is not available yet "
        "(it comes with the segmentation issue); use --semantics gt or files"
    )


def _warning_of_unknown_ids(
    read: Callable[[int], np.ndarray], classes: ClassTable, folder: Path
) -> Callable[[int], np.ndarray]:
    """`read`, warning once when the first label map read holds ids outside `classes` (other
    than unknown, 255): the gate takes them as unknown, so labels numbered by another table
    (e.g. a network's training ids) would pass without a word and the gate would do nothing."""
    checked = False

    def read_checked(index: int) -> np.ndarray:
        nonlocal checked
        labels = read(index)
        if not checked:
            checked = True
            foreign = classes.foreign_ids(np.bincount(labels.ravel(), minlength=256))
            if foreign:
                shown = ", ".join(map(str, foreign[:8])) + (", ..." if len(foreign) > 8 else "")
                log.warning(f"{folder}: label ids {shown} (frame {index}) are not in the class table "
                            f"({classes.source}); they count as unknown")
        return labels

    return read_checked


def _folded(path: Path, camera) -> np.ndarray:
    """The panorama label map at `path` folded back onto `camera`'s annular image, uint8 [H, W]."""
    from semvo.camera import Panorama

    panorama = read_labels(path)
    height, width = panorama.shape
    try:
        unfolding = Panorama.for_camera(camera, width, height)  # tables built once per size
    except ValueError as exc:
        raise SemvoError(f"{path}: cannot fold this {width}x{height} panorama back: {exc}") from exc
    return unfolding.fold_labels(panorama)
