"""`semvo train-seg` hands its words to the segmentation training (semvo.cli.segment)."""

import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[3]


def semvo(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "semvo.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=REPO_ROOT)


def test_train_seg_shows_the_training_options():
    done = semvo("train-seg", "--help")
    assert done.returncode == 0
    assert done.stdout.startswith("usage: semvo train-seg")
    assert "--resume" in done.stdout and "--max-minutes" in done.stdout


def test_train_seg_reports_a_missing_dataset_in_one_line(tmp_path):
    done = semvo("train-seg", tmp_path / "run", "--train", f"camvid:{tmp_path / 'nothing'}")
    assert done.returncode == 1
    assert done.stderr.strip().endswith("nothing: no such folder (needed by the camvid layout)")
    assert done.stderr.count("\n") == 1
