"""`semvo convert` (alias `from-video`): a video file of a recorded run becomes a sequence folder."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from semvo.cli import main
from semvo.errors import SequenceError
from semvo.io import Sequence
from semvo.io.video import video_to_sequence

SAMPLE = Path(__file__).resolve().parents[3] / "sequences" / "sample"
FRAMES = 40


@pytest.fixture(scope="module")
def sample_video(tmp_path_factory) -> Path:
    """The sample's first 40 frames as a 10 Hz MJPEG video."""
    path = tmp_path_factory.mktemp("video") / "run.avi"
    images = sorted((SAMPLE / "images").iterdir())[:FRAMES]
    first = cv2.imread(str(images[0]))
    size = (first.shape[1], first.shape[0])
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, size)
    for image in images:
        writer.write(cv2.imread(str(image)))
    writer.release()
    return path


def _times(out: Path) -> np.ndarray:
    return np.loadtxt(out / "times.txt", ndmin=1)


def test_the_frames_and_their_times_come_through(sample_video, tmp_path):
    out = tmp_path / "seq"
    assert video_to_sequence(sample_video, out, SAMPLE / "calib.yaml") == FRAMES
    sequence = Sequence(out)
    assert len(sequence) == FRAMES
    np.testing.assert_allclose(_times(out), np.arange(FRAMES) / 10.0, atol=1e-9)
    original = Sequence(SAMPLE).frame(5).image.astype(float)
    assert np.abs(sequence.frame(5).image.astype(float) - original).mean() < 3.0  # MJPEG's loss only


def test_every_start_and_max_frames_pick_the_frames(sample_video, tmp_path):
    calib = SAMPLE / "calib.yaml"
    video_to_sequence(sample_video, tmp_path / "a", calib, every=3, start_s=0.35, max_frames=3)
    np.testing.assert_allclose(_times(tmp_path / "a"), [0.4, 0.7, 1.0], atol=1e-9)
    assert video_to_sequence(sample_video, tmp_path / "b", SAMPLE / "calib.yaml", max_frames=2) == 2
    assert len(Sequence(tmp_path / "b")) == 2


def test_an_explicit_rate_times_the_frames(sample_video, tmp_path):
    video_to_sequence(sample_video, tmp_path / "seq", SAMPLE / "calib.yaml", every=2, rate_hz=30.0)
    np.testing.assert_allclose(_times(tmp_path / "seq"), np.arange(0, FRAMES, 2) / 30.0, atol=1e-12)


def test_an_interrupted_conversion_leaves_a_valid_prefix(sample_video, tmp_path, monkeypatch):
    """Interrupted after the 6th image is on disk but before its times.txt line: 5 frames remain."""
    written = []

    def write_then_interrupt(path, image, *args):
        done = imwrite(path, image, *args)
        if Path(path).parent.name == "images":
            written.append(Path(path))
            if len(written) == 6:
                raise KeyboardInterrupt
        return done

    imwrite = cv2.imwrite
    monkeypatch.setattr(cv2, "imwrite", write_then_interrupt)  # as a Ctrl-C would come
    with pytest.raises(KeyboardInterrupt):
        video_to_sequence(sample_video, tmp_path / "seq", SAMPLE / "calib.yaml")
    assert not written[-1].exists()
    assert len(Sequence(tmp_path / "seq")) == 5 == len(_times(tmp_path / "seq"))


def test_the_mask_is_checked_and_copied(sample_video, tmp_path):
    mask = np.full((480, 640), 255, np.uint8)
    cv2.imwrite(str(tmp_path / "mask.png"), mask)
    video_to_sequence(sample_video, tmp_path / "seq", SAMPLE / "calib.yaml", mask_path=tmp_path / "mask.png")
    assert (tmp_path / "seq" / "mask.png").is_file()
    cv2.imwrite(str(tmp_path / "small.png"), mask[:100, :100])
    with pytest.raises(SequenceError, match="small.png: mask is 100x100"):
        video_to_sequence(sample_video, tmp_path / "seq2", SAMPLE / "calib.yaml",
                          mask_path=tmp_path / "small.png")


def test_a_calibration_of_another_size_is_refused_before_writing(sample_video, tmp_path):
    calib = tmp_path / "calib.yaml"
    calib.write_text("model: pinhole\nwidth: 320\nheight: 240\nfx: 200\nfy: 200\ncx: 160\ncy: 120\n")
    with pytest.raises(SequenceError, match=r"frames are 640x480, but .*calib.yaml is for 320x240"):
        video_to_sequence(sample_video, tmp_path / "seq", calib)
    assert not (tmp_path / "seq").exists()


@pytest.mark.parametrize("make_input, options, message", [
    (lambda d: d / "missing.mp4", [], "video not found"),
    (lambda d: SAMPLE / "calib.yaml", [], "cannot be opened as a video"),
    (None, ["--every", "0"], "--every must be at least 1"),
    (None, ["--rate", "-5"], "--rate must be a frame rate"),
])
def test_bad_input_is_one_line_exit_1(sample_video, tmp_path, capsys, make_input, options, message):
    video = sample_video if make_input is None else make_input(tmp_path)
    args = ["from-video", str(video), str(tmp_path / "seq"), "--calib", str(SAMPLE / "calib.yaml"), *options]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_a_video_given_to_run_without_a_calibration_asks_for_one(sample_video, capsys):
    assert main(["run", str(sample_video)]) == 1
    err = capsys.readouterr().err
    assert "a video carries no calibration: give the camera's with --calib CALIB" in err


def test_semvo_run_reads_a_video_as_it_is(sample_video, tmp_path):
    run_dir = tmp_path / "run"
    assert main(["-q", "run", str(sample_video), "--calib", str(SAMPLE / "calib.yaml"), "--out", str(run_dir),
                 "--max-frames", "20"]) == 0
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["source"]["kind"] == "video" and summary["source"]["path"] == str(sample_video.resolve())
    assert summary["status"] == "ok" and summary["frames"] == 20 and summary["tracked_fraction"] >= 0.9
    assert "ape_trans_rmse" not in summary  # a video carries no ground truth


def test_the_command_writes_a_sequence_that_runs(sample_video, tmp_path, capsys):
    out = tmp_path / "seq"
    assert main(["-q", "from-video", str(sample_video), str(out), "--calib", str(SAMPLE / "calib.yaml")]) == 0
    assert f"wrote {out} ({FRAMES} frames" in capsys.readouterr().out
    assert main(["-q", "run", str(out), "--out", str(tmp_path / "run")]) == 0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["tracked_fraction"] >= 0.9
