"""`semvo simulate` end to end on a tiny run, read back by semvo.io.Sequence."""

import numpy as np
import pytest

from semvo.cli import main
from semvo.io import Sequence, read_labels
from semvo.io.motion import read_motion_mask


@pytest.mark.slow
def test_simulate_writes_a_sequence_that_reads_back(tmp_path, capsys):
    out = tmp_path / "sim"
    code = main(["simulate", str(out), "--scenario", "campus-dynamic", "--frames", "3", "--seed", "2",
                 "--workers", "1", "--resolution", "320x240", "--panoramas", "--pinhole-views", "2"])
    assert code == 0
    sequence = Sequence(out)
    assert len(sequence) == 3 and sequence.has_semantics and sequence.has_depth
    assert sequence.camera.width == 320 and sequence.camera.height == 240
    assert np.array_equal(sequence.groundtruth.timestamps, sequence.timestamps)
    assert sequence.rate_hz == 10.0 and sequence.name == "campus-dynamic-2"
    frame = sequence.frame(1, semantics=True, depth=True)
    assert frame.image.shape == (240, 320, 3)
    valid = sequence.camera.valid_mask()
    assert np.mean(frame.semantics[valid] != 255) == 1.0
    assert np.nanmax(frame.depth_m) > 5.0
    assert np.all(np.isnan(frame.depth_m[frame.semantics == 16]))
    assert len(list((out / "panoramas").glob("*.png"))) == 3
    assert len(list((out / "pinhole_views" / "images").glob("*.png"))) == 2
    view_labels = read_labels(out / "pinhole_views" / "labels" / "000000.png")
    assert view_labels.shape == (256, 512)
    classes = {c.name for c in sequence.classes}
    assert {"car", "person", "sky"} <= classes
    moving = read_motion_mask(out / "motion" / "000001.png", (240, 320))
    dynamic = np.isin(frame.semantics, [c.id for c in sequence.classes if c.dynamic])
    assert moving.any() and np.all(dynamic[moving])  # only agents move (standing ones do not)
    capsys.readouterr()
    assert main(["info", str(out), "--check"]) == 0
    assert "see moving agents (motion/" in capsys.readouterr().out


def test_simulate_list(capsys):
    assert main(["simulate", "--list"]) == 0
    assert "campus-dynamic" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["--scenario", "moon-base"], "unknown scenario"),
    (["--resolution", "big"], "WIDTHxHEIGHT"),
    (["--resolution", "300x300"], "4:3"),
    (["--resolution", "40000x30000"], "width and height must be from 16 to 8192 px"),
    (["--resolution", "0x0"], "width and height must be from 16 to 8192 px"),
    (["--agent-density", "-2"], "--agent-density"),
])
def test_simulate_bad_input_is_one_line_exit_1(tmp_path, capsys, args, message):
    assert main(["simulate", str(tmp_path / "out"), "--frames", "1", *args]) == 1
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()  # refused before any folder is made


def test_simulate_refuses_a_non_empty_folder(tmp_path, capsys):
    (tmp_path / "x.txt").write_text("keep me")
    assert main(["simulate", str(tmp_path), "--frames", "1", "--resolution", "160x120"]) == 1
    assert "not empty" in capsys.readouterr().err
    assert main(["simulate"]) == 1


@pytest.mark.slow
def test_output_does_not_depend_on_the_number_of_workers(tmp_path):
    from semvo.sim.scenarios import get_scenario
    from semvo.sim.simulate import simulate_sequence

    scenario = get_scenario("rapid-motion")
    for workers in (1, 2):
        simulate_sequence(scenario, tmp_path / f"w{workers}", 3, 5, (160, 120), image_format="png",
                          workers=workers)
    for name in ("times.txt", "groundtruth.txt", "images/000002.png", "semantics/000001.png",
                 "depth/000000.png"):
        assert (tmp_path / "w1" / name).read_bytes() == (tmp_path / "w2" / name).read_bytes(), name


def test_an_interrupted_run_keeps_a_valid_prefix(tmp_path):
    """Frames rendered but not yet recorded in times.txt are removed when the writer closes."""
    from semvo.sim.simulate import pal_camera
    from semvo.sim.writer import SequenceWriter, write_frame_files

    camera = pal_camera(160, 120)
    image = np.full((120, 160, 3), 90, np.uint8)
    labels = np.zeros((120, 160), np.uint8)
    with SequenceWriter(tmp_path / "run", camera, "cut", "interrupted", 10.0) as writer:
        for index in range(3):
            write_frame_files(tmp_path / "run", index, image, labels, labels > 0, np.full((120, 160), 2.0),
                              "png", None)
        writer.append(0.0, np.eye(4))
        writer.append(0.1, np.eye(4))
    sequence = Sequence(tmp_path / "run")
    assert len(sequence) == 2 and sequence.has_depth
    assert np.allclose(sequence.read_depth(1)[camera.valid_mask()], 2.0)
