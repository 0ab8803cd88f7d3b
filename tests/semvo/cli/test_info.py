"""`semvo info` on a tiny sequence, with --check's label summary (semvo.cli.info)."""

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
from sequence_factory import make_sequence

REPO_ROOT = Path(__file__).resolve().parents[3]


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "semvo.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=REPO_ROOT)


def test_info_on_a_tiny_sequence(tmp_path):
    root = make_sequence(tmp_path / "seq")
    result = run_cli("info", root, "--check")
    assert result.returncode == 0, result.stderr
    assert "frames        4" in result.stdout and "ground truth  yes" in result.stdout
    assert "path length   1.50 m" in result.stdout and "all 4 frames read" in result.stdout


def test_info_check_sums_up_the_labels_and_names_ids_of_no_class(tmp_path):
    root = make_sequence(tmp_path / "seq")  # frames labelled 0, 1, 2, 0 all over
    result = run_cli("info", root, "--check", "-q")
    assert result.returncode == 0, result.stderr
    summary = "labels:       road 50.0%, sidewalk 25.0%, crosswalk 25.0%, of the labelled pixels"
    assert summary in result.stdout
    assert "dynamic classes (car, person, rider, bicycle) 0.0%; unknown (255) 0.0%" in result.stdout
    assert "warning" not in result.stdout
    cv2.imwrite(str(root / "semantics" / "000002.png"), np.full((72, 96), 240, np.uint8))
    result = run_cli("info", root, "--check", "-q")
    assert "label ids 240 (25.0% of the pixels) are not in the class table" in result.stdout
