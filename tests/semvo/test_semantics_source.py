"""Label sources of a run: labels numbered by another table are reported, not silently ignored."""

import logging
from pathlib import Path

import numpy as np
import pytest

from semvo.classes import ClassTable
from semvo.errors import SemvoError


def _gt_labels(tmp_path, maps: list[np.ndarray]):
    """The label reader of `--semantics gt` over a tiny sequence whose label maps are `maps`."""
    from sequence_factory import make_sequence

    from semvo.config import SemanticsConfig, SemanticsMode
    from semvo.io import Sequence, write_labels
    from semvo.semantics_source import label_reader

    root = make_sequence(tmp_path / "seq", frames=len(maps))
    for index, labels in enumerate(maps):
        write_labels(root / "semantics" / f"{index:06d}.png", labels)
    sequence = Sequence(root)
    return label_reader(sequence, SemanticsConfig(mode=SemanticsMode.GT)), sequence


def test_ids_outside_the_class_table_are_warned_about_once(tmp_path, caplog):
    from sequence_factory import HEIGHT, WIDTH

    classes = ClassTable.load()
    maps = [np.full((HEIGHT, WIDTH), classes["person"].id, np.uint8) for _ in range(3)]
    maps[0][0, :3] = [200, 240, 255]  # two ids of no class, and unknown
    read, sequence = _gt_labels(tmp_path, maps)
    with caplog.at_level(logging.WARNING):
        for index in range(3):
            assert np.array_equal(read(index), maps[index])  # the labels themselves pass unchanged
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert warnings == [f"{sequence.path / 'semantics'}: label ids 200, 240 (frame 0) are not in the class "
                        f"table ({sequence.classes.source}); they count as unknown"]


def test_labels_of_the_table_give_no_warning(tmp_path, caplog):
    from sequence_factory import HEIGHT, WIDTH

    classes = ClassTable.load()
    labels = np.full((HEIGHT, WIDTH), 255, np.uint8)
    labels[0, : len(classes)] = [c.id for c in classes]
    read, _ = _gt_labels(tmp_path, [labels])
    with caplog.at_level(logging.WARNING):
        read(0)
    assert not caplog.records


SAMPLE = Path(__file__).resolve().parents[2] / "sequences" / "sample"


def _panorama_labels(folder: Path, frames: int = 3) -> Path:
    """The sample's first ground-truth label maps unfolded to 1024-wide panoramas in `folder`."""
    from semvo.camera import Panorama
    from semvo.io import Sequence, read_labels, write_labels

    sequence = Sequence(SAMPLE)
    unfolding = Panorama.for_camera(sequence.camera, 1024)
    folder.mkdir()
    for path in sequence.image_paths[:frames]:
        annular = read_labels(SAMPLE / "semantics" / f"{path.stem}.png")
        write_labels(folder / f"{path.stem}.png", unfolding.unfold_labels(annular))
    return folder


def test_unfolded_label_files_are_folded_back_onto_the_annular_image(tmp_path):
    import dataclasses

    from semvo.config import SemanticsConfig, SemanticsMode
    from semvo.io import Sequence, read_labels
    from semvo.semantics_source import label_reader

    sequence = Sequence(SAMPLE)
    sequence.image_paths = sequence.image_paths[:3]
    folder = _panorama_labels(tmp_path / "pano")
    config = dataclasses.replace(SemanticsConfig(), mode=SemanticsMode.FILES, semantics_dir=str(folder),
                                 labels_unfolded=True)
    folded = label_reader(sequence, config)(1)
    truth = read_labels(SAMPLE / "semantics" / "000001.png")
    assert folded.shape == truth.shape
    labelled = (truth != 255) & (folded != 255)
    assert labelled.sum() > 0.9 * (truth != 255).sum()  # the band of the panorama covers the annulus
    assert np.mean(folded[labelled] == truth[labelled]) > 0.95  # nearest there and back: edges differ
    with pytest.raises(SemvoError, match="label map is 1024x224, the camera is 640x480; for labels of "
                                         "unfolded panoramas add --labels-unfolded"):
        label_reader(sequence, dataclasses.replace(config, labels_unfolded=False))


def test_semvo_run_takes_unfolded_labels_with_the_flag_and_says_so_without(tmp_path):
    import subprocess
    import sys

    from semvo.io import Sequence

    folder = _panorama_labels(tmp_path / "pano", frames=len(Sequence(SAMPLE)))

    def run(*extra):
        command = [sys.executable, "-m", "semvo.cli", "run", str(SAMPLE), "--semantics", "files",
                   "--semantics-dir", str(folder), "--max-frames", "30", "-q", *extra]
        return subprocess.run(command, capture_output=True, text=True)

    refused = run("--out", str(tmp_path / "refused"))
    assert refused.returncode == 1 and "add --labels-unfolded" in refused.stderr
    assert not (tmp_path / "refused").exists()
    result = run("--out", str(tmp_path / "run"), "--labels-unfolded")
    assert result.returncode == 0, result.stderr
    rows = (tmp_path / "run" / "stats.csv").read_text().split()[1:]
    assert sum(int(row.split(",")[4]) for row in rows) > 0  # the folded labels reached the gate
