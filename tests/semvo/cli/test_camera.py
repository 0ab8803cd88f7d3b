"""`semvo calib`, `semvo unfold`, `semvo fold` on small images (semvo.cli.camera)."""

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np

from semvo.cli import main

REPO_ROOT = Path(__file__).resolve().parents[3]
CALIB_640 = REPO_ROOT / "sequences" / "calib" / "semvo_pal_640x480.yaml"


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "semvo.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=REPO_ROOT)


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


def test_unfold_rejects_an_image_of_another_size(tmp_path):
    cv2.imwrite(str(tmp_path / "small.png"), np.zeros((100, 100), np.uint8))
    result = run_cli("unfold", tmp_path / "small.png", "--calib", CALIB_640, "-o", tmp_path / "o.png")
    assert result.returncode == 1 and "image is 100x100, the calibration" in result.stderr
    assert not (tmp_path / "o.png").exists()


def test_unfold_and_fold_refuse_bad_outputs_and_sizes_before_any_work(tmp_path):
    frame = tmp_path / "frame.png"
    cv2.imwrite(str(frame), np.zeros((480, 640), np.uint8))
    before = frame.read_bytes()
    cases = [
        (["unfold", frame, "-o", frame], "frame.png: the output would overwrite the input"),
        (["fold", frame, "-o", frame], "frame.png: the output would overwrite the input"),
        (["unfold", frame, "-o", tmp_path / "x.xyz"],
         "x.xyz: the output must be a .png or .jpg or .jpeg file"),
        (["unfold", frame, "--labels", "-o", tmp_path / "x.jpg"], "x.jpg: the output must be a .png file"),
        (["unfold", frame, "-o", tmp_path / "p.png", "--width", "1000000"],
         "--width must be from 16 to 16384 px, got 1000000"),
        (["unfold", frame, "-o", tmp_path / "p.png", "--height", "2"],
         "--height must be from 16 to 16384 px"),
    ]
    for args, message in cases:
        result = run_cli(*args[:2], "--calib", CALIB_640, *args[2:])
        assert result.returncode == 1 and message in result.stderr, (args, result.stderr)
        assert result.stderr.count("\n") == 1
    assert frame.read_bytes() == before
    assert not (tmp_path / "p.png").exists() and not (tmp_path / "x.xyz").exists()
