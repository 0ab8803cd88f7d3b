"""Training end to end on a tiny dataset: the loss falls, --resume continues, bad input is one line."""

import json

import pytest
import torch
import torch.nn.functional as F

from segmentation import checkpoint
from segmentation.datasets import load_sample, open_source
from segmentation.train import main, parse_args, to_tensor


def training_loss(run_dir, data, table) -> float:
    """Mean cross-entropy of run_dir/last.pt over the whole images of `data` (eval mode)."""
    loaded = checkpoint.load(run_dir / "last.pt", bf16=False)
    network = loaded.network.eval()
    losses = []
    with torch.no_grad():
        for sample in open_source(f"folders:{data}", "train", loaded.classes):
            image, labels = load_sample(sample)
            logits = network(to_tensor(image)[None])
            losses.append(F.cross_entropy(logits, torch.from_numpy(labels).long()[None]).item())
    return sum(losses) / len(losses)


def train(*options: str) -> int:
    return main(parse_args([str(o) for o in options]))


@pytest.mark.slow
def test_a_tiny_run_lowers_the_loss_and_resumes(tmp_path, labelled_folder, three_class_table):
    run = tmp_path / "run"
    common = ["--no-progress", "--threads", "1"]
    assert (
        train(
            run,
            "--model",
            "swiftnet",
            "--classes",
            three_class_table,
            "--train",
            f"folders:{labelled_folder}",
            "--crop",
            "64x32",
            "--batch",
            "3",
            "--lr",
            "3e-3",
            "--steps",
            "1",
            *common,
        )
        == 0
    )
    before = training_loss(run, labelled_folder, three_class_table)
    assert train(run, "--resume", "--steps", "24", "--val-every", "100", *common) == 0
    after = training_loss(run, labelled_folder, three_class_table)
    assert after < 0.7 * before
    assert checkpoint.load(run / "last.pt").training["step"] == 25


def test_validation_writes_per_class_iou(tmp_path, make_labelled_folder, three_class_table):
    train_dir = make_labelled_folder(tmp_path / "train")
    val_dir = make_labelled_folder(tmp_path / "val", count=2, seed=1)
    run = tmp_path / "run"
    assert (
        train(
            run,
            "--model",
            "swaftnet",
            "--classes",
            three_class_table,
            "--train",
            f"folders:{train_dir}",
            "--val",
            f"folders:{val_dir}",
            "--crop",
            "64x32",
            "--batch",
            "2",
            "--steps",
            "2",
            "--no-progress",
        )
        == 0
    )
    metrics = json.loads((run / "metrics.json").read_text())
    assert set(metrics["iou"]) == {"red", "green", "blue"}
    assert metrics["step"] == 2 and metrics["images"] == 4
    assert (run / "history.csv").read_text().splitlines()[0].startswith("step,images,epochs")


def test_bad_input_is_one_line_and_exit_code_1(tmp_path, capsys, labelled_folder, three_class_table):
    assert train(tmp_path / "run", "--train", f"camvid:{tmp_path / 'nowhere'}", "--steps", "1") == 1
    message = capsys.readouterr().err.strip()
    assert message == f"error: {tmp_path / 'nowhere'}: no such folder (needed by the camvid layout)"
    assert not (tmp_path / "run").exists()
    folders = ["--classes", three_class_table, "--train", f"folders:{labelled_folder}", "--batch", "2"]
    assert train(tmp_path / "run", *folders) == 1
    assert "give a limit" in capsys.readouterr().err
    assert train(tmp_path / "run", *folders, "--steps", "1", "--segments", "4", "--crop", "96x32") == 1
    assert "--crop 96x32: with 4 segments the width must be a multiple of 128" in capsys.readouterr().err
    assert train(tmp_path / "other", "--resume", "--steps", "1") == 1
    assert "last.pt: no such checkpoint" in capsys.readouterr().err
