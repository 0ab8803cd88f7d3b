"""The CLI end to end: help, version, each command on small inputs, one-line errors (exit 1)."""

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from sequence_factory import make_sequence

from semvo.cli import main

REPO_ROOT = Path(__file__).resolve().parents[2]
CALIB_640 = REPO_ROOT / "sequences" / "calib" / "semvo_pal_640x480.yaml"
SAMPLE = REPO_ROOT / "sequences" / "sample"


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "semvo.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=REPO_ROOT)


def test_help_lists_every_command_and_version_prints():
    result = run_cli("--help")
    assert result.returncode == 0
    for command in ("info", "calib", "unfold", "fold", "eval", "simulate"):
        assert f"    {command} " in result.stdout
    assert run_cli("--version").stdout.startswith("semvo ")


def test_calib_describes_and_converts(tmp_path, capsys):
    assert main(["calib", str(CALIB_640), "--to", str(tmp_path / "c.yaml")]) == 0
    out = capsys.readouterr().out
    assert "model:          ocam" in out and "deg from the axis" in out
    assert (tmp_path / "c.yaml").read_text().count("model: ocam") == 1


def test_unfold_then_fold(tmp_path):
    rng = np.random.default_rng(0)
    image = cv2.GaussianBlur(rng.integers(0, 255, (480, 640, 3), dtype=np.uint8), (0, 0), 3)
    cv2.imwrite(str(tmp_path / "frame.png"), image)
    assert main(["unfold", str(tmp_path / "frame.png"), "--calib", str(CALIB_640), "-o",
                 str(tmp_path / "pano.png"), "--width", "1024"]) == 0
    panorama = cv2.imread(str(tmp_path / "pano.png"))
    assert panorama.shape[1] == 1024 and 200 < panorama.shape[0] < 250
    assert main(["fold", str(tmp_path / "pano.png"), "--calib", str(CALIB_640), "-o",
                 str(tmp_path / "back.png")]) == 0
    assert cv2.imread(str(tmp_path / "back.png")).shape == (480, 640, 3)


def test_fold_labels_uses_255_where_nothing_maps(tmp_path):
    cv2.imwrite(str(tmp_path / "labels.png"), np.full((200, 900), 7, np.uint8))
    assert main(["fold", str(tmp_path / "labels.png"), "--calib", str(CALIB_640), "-o",
                 str(tmp_path / "folded.png"), "--labels"]) == 0
    folded = cv2.imread(str(tmp_path / "folded.png"), cv2.IMREAD_UNCHANGED)
    assert set(np.unique(folded)) == {7, 255}
    assert folded[240, 320] == 255 and folded[240, 320 + 160] == 7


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


@pytest.mark.parametrize("args, message", [
    (["info", "no/such/sequence"], "semvo info: error: no/such/sequence: sequence folder not found"),
    (["run", "pyproject.toml"],
     "semvo run: error: pyproject.toml: a file, not a sequence folder (see sequences/README.md)"),
    (["calib", "missing.yaml"], "semvo calib: error: missing.yaml: calibration file not found"),
    (["unfold", "missing.png", "--calib", str(CALIB_640), "-o", "x.png"],
     "semvo unfold: error: missing.png: image file not found"),
    (["unfold", "pyproject.toml", "--calib", str(CALIB_640), "-o", "x.png"],
     "semvo unfold: error: pyproject.toml: cannot read the image (empty or not a PNG/JPEG)"),
    (["unfold", str(SAMPLE / "images" / "000000.jpg"), "--calib", str(SAMPLE / "calib.yaml"),
      "-o", "pyproject.toml/x.png"],
     "semvo unfold: error: pyproject.toml: cannot create the folder: pyproject.toml is a file, not a folder"),
    (["compare", str(SAMPLE), "--out", "pyproject.toml/cmp"],
     "semvo compare: error: pyproject.toml/cmp: cannot create the folder: pyproject.toml is a file, not a "
     "folder"),
    # refused before anything is rendered or run, not after hours
    (["bench", "--frames", "0"], "semvo bench: error: --frames must be at least 1, got 0"),
    (["compare", str(SAMPLE), "--out", "unwritten", "--ransac-seeds", "-1"],
     "semvo compare: error: --ransac-seeds: need distinct seeds >= 0, got [-1]"),
    (["bench", "--ransac-seeds", "0", "0"],
     "semvo bench: error: --ransac-seeds: need distinct seeds >= 0, got [0, 0]"),
    (["simulate", "unwritten", "--scenario", "campus-static", "--seed", "-3"],
     "semvo simulate: error: --seed must be >= 0, got -3"),
    (["bench", "--results", "tests"],
     "semvo bench: error: tests: is a folder; the results need a file name (e.g. RESULTS.md)"),
])
def test_errors_are_one_line_with_exit_code_1(args, message):
    result = run_cli(*args)
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    assert result.stderr.strip().splitlines() == [message]


def test_unfold_rejects_an_image_of_another_size(tmp_path):
    cv2.imwrite(str(tmp_path / "small.png"), np.zeros((100, 100), np.uint8))
    result = run_cli("unfold", tmp_path / "small.png", "--calib", CALIB_640, "-o", tmp_path / "o.png")
    assert result.returncode == 1 and "image is 100x100, the calibration" in result.stderr
    assert not (tmp_path / "o.png").exists()
