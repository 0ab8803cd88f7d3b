"""`semvo calib`, `semvo unfold`, `semvo fold` on small images (semvo.cli.camera)."""

import re
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from semvo.camera import load_calibration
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


def _ring_frame(path, size_wh, center_xy, radii):
    rng = np.random.default_rng(1)
    width, height = size_wh
    rows, cols = np.indices((height, width))
    radius = np.hypot(cols - center_xy[0], rows - center_xy[1])
    ring = (radius >= radii[0]) & (radius <= radii[1])
    image = rng.integers(40, 255, (height, width), dtype=np.uint8) * ring
    cv2.imwrite(str(path), (image + rng.integers(0, 6, image.shape)).astype(np.uint8))
    return path


@pytest.mark.shared_data
def test_a_real_pal_calibration_gets_its_annulus_from_a_frame(shared_data_dir, tmp_path, capsys):
    """OCamCalib's calib_results.txt carries no annulus: the field of view then runs from the axis;
    measured from a frame with the ring its authors give (centre 640.99/490.94, r 160..500) it
    is the lens' useful band."""
    calibration = shared_data_dir / "pal_calib" / "lfvio_pal_calib_results.txt"
    assert main(["calib", str(calibration)]) == 0
    captured = capsys.readouterr()
    assert "field of view:  360 deg azimuth, 0.0.." in captured.out
    assert captured.err.strip().splitlines() == [
        f"warning: {calibration}: no annulus in this PAL calibration, so the whole image circle is used; "
        f"measure it with `semvo calib {calibration} --annulus-from IMAGE --to calib.yaml`"]
    frame = _ring_frame(tmp_path / "frame.png", (1280, 960), (640.99, 490.94), (160, 500))
    written_path = tmp_path / "c.yaml"
    assert main(["calib", str(calibration), "--annulus-from", str(frame), "--to", str(written_path)]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    fov = re.search(r"field of view:  360 deg azimuth, ([\d.]+)\.\.([\d.]+) deg", captured.out)
    # 38..117 deg around the calibration's centre; the ring's own centre lies 6 px from it
    assert abs(float(fov[1]) - 36.5) < 1.0 and abs(float(fov[2]) - 118.2) < 1.0
    written = load_calibration(written_path)
    np.testing.assert_allclose(written.annulus_center, (640.99, 490.94), atol=0.3)
    np.testing.assert_allclose(written.annulus, (160, 500), atol=1.5)


def test_fold_and_unfold_warn_about_a_calibration_without_annulus(tmp_path, capsys):
    data = yaml.safe_load(CALIB_640.read_text())
    del data["annulus"]
    calibration = tmp_path / "calib.yaml"
    calibration.write_text(yaml.safe_dump(data))
    frame = _ring_frame(tmp_path / "frame.png", (640, 480), (319.5, 239.5), (80, 230))
    assert main(["unfold", str(frame), "--calib", str(calibration), "-o", str(tmp_path / "p.png")]) == 0
    panorama, annular = str(tmp_path / "p.png"), str(tmp_path / "a.png")
    assert main(["fold", panorama, "--calib", str(calibration), "-o", annular]) == 0
    warnings = capsys.readouterr().err.strip().splitlines()
    assert len(warnings) == 2 and all("no annulus in this PAL calibration" in w and "--annulus-from" in w
                                      for w in warnings)
    assert main(["calib", str(CALIB_640), "--annulus-from", str(frame)]) == 0  # replaces the file's
    measured = re.search(r"annulus measured from .*: r = (\d+)\.\.(\d+) px around \(319\.5\d, 239\.5\d\)",
                         capsys.readouterr().out)
    assert abs(int(measured[1]) - 80) <= 1 and abs(int(measured[2]) - 230) <= 1


@pytest.mark.parametrize("make_input, message", [
    (lambda d: (d / "small.png", cv2.imwrite(str(d / "small.png"), np.zeros((48, 64), np.uint8)))[0],
     "small.png: image is 64x48, the calibration"),
    (lambda d: (d / "flat.png", cv2.imwrite(str(d / "flat.png"), np.full((480, 640), 128, np.uint8)))[0],
     "flat.png: no dark centre inside a lit ring"),
])
def test_annulus_from_a_frame_that_cannot_give_one_is_one_line_exit_1(tmp_path, capsys, make_input, message):
    assert main(["calib", str(CALIB_640), "--annulus-from", str(make_input(tmp_path))]) == 1
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
