"""Every YAML file semvo is given is read safely: aliases refused, problems told in one line."""

import subprocess
import sys
import time
from pathlib import Path

import pytest
from sequence_factory import make_sequence

from semvo.camera import load_calibration
from semvo.classes import ClassTable
from semvo.config_io import ConfigError, load_overrides
from semvo.errors import CalibrationError, SequenceError
from semvo.io import Sequence
from semvo.yaml_io import parse_yaml

REPO_ROOT = Path(__file__).resolve().parents[2]

# A few hundred bytes that a plain YAML loader expands into billions of list items.
ALIAS_BOMB = "\n".join(
    ["a: &a [x, x, x, x, x, x, x, x, x]"]
    + [f"{chr(98 + k)}: &{chr(98 + k)} [{', '.join([f'*{chr(97 + k)}'] * 9)}]" for k in range(8)]
) + "\n"


def test_aliases_are_refused_before_they_expand():
    started = time.perf_counter()
    with pytest.raises(ValueError, match=r"line 2, column \d+: aliases \(\*name\) are not accepted"):
        parse_yaml(ALIAS_BOMB)
    assert time.perf_counter() - started < 1.0  # refused, not expanded and then refused


def test_anchors_without_aliases_and_plain_documents_are_read():
    assert parse_yaml("name: &n walk\nrate_hz: 10\n") == {"name": "walk", "rate_hz": 10}
    assert parse_yaml("") is None


def test_malformed_yaml_is_one_line_with_line_and_column():
    with pytest.raises(ValueError) as info:
        parse_yaml("name: run\nrate_hz: [10\n")
    assert "\n" not in str(info.value)
    assert str(info.value).startswith("line 3, column 1: ")


def test_every_reader_refuses_an_alias_bomb_naming_the_file(tmp_path):
    sequence = make_sequence(tmp_path / "seq")
    (sequence / "meta.yaml").write_text(ALIAS_BOMB.replace("a:", "name:", 1))
    with pytest.raises(SequenceError, match=r"meta.yaml: cannot read meta.yaml \(line 2, .*aliases"):
        Sequence(sequence)
    config = tmp_path / "run.yaml"
    config.write_text(ALIAS_BOMB)
    with pytest.raises(ConfigError, match=r"run.yaml: cannot read the configuration \(line 2, .*aliases"):
        load_overrides(config)
    classes = tmp_path / "classes.yaml"
    classes.write_text(ALIAS_BOMB)
    with pytest.raises(SequenceError, match=r"classes.yaml: cannot read the class table \(line 2, .*aliases"):
        ClassTable.load(classes)
    calib = tmp_path / "calib.yaml"
    calib.write_text(ALIAS_BOMB)
    with pytest.raises(CalibrationError, match=r"calib.yaml: not valid YAML \(line 2, .*aliases"):
        load_calibration(calib)


def test_meta_yaml_name_must_be_text(tmp_path):
    sequence = make_sequence(tmp_path / "seq")
    (sequence / "meta.yaml").write_text("name: [a, b]\n")
    with pytest.raises(SequenceError, match=r"meta.yaml: 'name' must be text, got list \['a', 'b'\]"):
        Sequence(sequence)


def test_the_cli_reports_a_malformed_config_in_one_line(tmp_path):
    config = tmp_path / "run.yaml"
    config.write_text("tracking:\n  ransac_threshold_px: [1\n")
    done = subprocess.run(
        [sys.executable, "-m", "semvo.cli", "run", "sequences/sample", "--config", str(config),
         "--out", str(tmp_path / "run")],
        capture_output=True, text=True, cwd=REPO_ROOT,
    )
    assert done.returncode == 1
    assert done.stderr.count("\n") == 1 and "run.yaml: cannot read the configuration (line 3" in done.stderr
    assert not (tmp_path / "run").exists()
