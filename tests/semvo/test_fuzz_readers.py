"""Random bytes and random mutations of valid files, thrown at every reader of what users give
semvo (times.txt, groundtruth.txt, calib.yaml, meta.yaml, configuration overrides, label PNGs):
each either reads the file or raises SemvoError with a one-line message, quickly; never another
exception."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sequence_factory import HEIGHT, WIDTH, make_sequence

from semvo.camera import load_calibration
from semvo.config import make_config
from semvo.config_io import load_overrides
from semvo.errors import SemvoError
from semvo.io import Sequence, read_labels

REPO_ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = 60
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=2000,  # ms per example: a reader must not hang or blow up on a small file
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    derandomize=True,  # the same examples every run: a failure here is reproducible
)


@st.composite
def mutated(draw, valid: bytes) -> bytes:
    """`valid` with a few bytes flipped, inserted or deleted, or cut short."""
    data = bytearray(valid)
    for _ in range(draw(st.integers(1, 6))):
        position = draw(st.integers(0, max(len(data) - 1, 0)))
        action = draw(st.sampled_from(["flip", "insert", "delete", "cut"]))
        if action == "flip" and data:
            data[position] ^= draw(st.integers(1, 255))
        elif action == "insert":
            data[position:position] = draw(st.binary(min_size=1, max_size=8))
        elif action == "delete" and data:
            del data[position]
        elif action == "cut":
            del data[position:]
    return bytes(data)


def contents(valid: bytes):
    """Random bytes, random text, and mutations of a valid file."""
    return st.one_of(st.binary(max_size=600), st.text(max_size=300).map(str.encode), mutated(valid))


def _one_line_or_success(read) -> None:
    try:
        read()
    except SemvoError as error:
        assert "\n" not in str(error), str(error)


@pytest.fixture(scope="module")
def sequence_root(tmp_path_factory) -> Path:
    root = make_sequence(tmp_path_factory.mktemp("fuzz") / "seq", frames=3, depth=False)
    (root / "meta.yaml").write_text("name: fuzz\nrate_hz: 10\ndescription: a tiny sequence\n")
    return root


def _fuzz_sequence_file(root: Path, name: str, data: bytes) -> None:
    """Sequence(root) with `name` replaced by `data` (the valid file restored afterwards)."""
    path = root / name
    valid = path.read_bytes()
    path.write_bytes(data)
    try:
        _one_line_or_success(lambda: Sequence(root))
    finally:
        path.write_bytes(valid)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["times.txt", "groundtruth.txt", "meta.yaml", "calib.yaml"])
def test_sequence_files(sequence_root, name):
    @FUZZ
    @given(data=contents((sequence_root / name).read_bytes()))
    def check(data):
        _fuzz_sequence_file(sequence_root, name, data)

    check()


@pytest.mark.slow
def test_calibration_files(tmp_path):
    valid = (REPO_ROOT / "sequences" / "calib" / "semvo_pal_640x480.yaml").read_bytes()
    path = tmp_path / "calib.yaml"

    @FUZZ
    @given(data=contents(valid))
    def check(data):
        path.write_bytes(data)
        _one_line_or_success(lambda: load_calibration(path))

    check()


@pytest.mark.slow
def test_configuration_overrides(tmp_path):
    valid = b"tracking:\n  ransac_threshold_px: 1.5\nkeyframes:\n  window_size: 6\nseed: 3\n"
    path = tmp_path / "run.yaml"

    @FUZZ
    @given(data=contents(valid))
    def check(data):
        path.write_bytes(data)
        _one_line_or_success(lambda: make_config("default", load_overrides(path), str(path)))

    check()


@pytest.mark.slow
def test_label_maps(tmp_path):
    labels = np.random.default_rng(0).integers(0, 12, (HEIGHT, WIDTH)).astype(np.uint8)
    ok, encoded = cv2.imencode(".png", labels)
    assert ok
    path = tmp_path / "labels.png"

    @FUZZ
    @given(data=contents(encoded.tobytes()))
    def check(data):
        path.write_bytes(data)
        _one_line_or_success(lambda: read_labels(path, (HEIGHT, WIDTH)))

    check()


def test_a_mutated_file_is_restored(sequence_root):
    """The sequence tests above put each valid file back: the fixture stays valid."""
    backup = sequence_root.parent / "backup"
    shutil.copytree(sequence_root, backup)
    _fuzz_sequence_file(sequence_root, "times.txt", b"\xff\xfe")
    assert (sequence_root / "times.txt").read_bytes() == (backup / "times.txt").read_bytes()
    assert len(Sequence(sequence_root)) == 3
