"""The `semvo` command line end to end: help, version, dispatch, one-line errors (exit 1)."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

from semvo.cli import build_parser, main

REPO_ROOT = Path(__file__).resolve().parents[3]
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
    (["bench", "--suite", "crowd"],
     "semvo bench: error: --suite: unknown suite 'crowd' (known: default, dynamic)"),
    (["bench", "--seeds", "901"],
     "semvo bench: error: --seeds: only for --suite dynamic (the default suite renders fixed seeds at each "
     "scenario's resolution)"),
    (["bench", "--suite", "dynamic", "--seeds", "901", "901"],
     "semvo bench: error: --seeds: need distinct world seeds >= 0, got [901, 901]"),
    (["bench", "--suite", "dynamic", "--frames", "0"],
     "semvo bench: error: --frames must be at least 1, got 0"),
    (["bench", "--suite", "dynamic", "--resolution", "640"],
     "semvo bench: error: resolution '640' must look like WIDTHxHEIGHT, e.g. 1280x960"),
    (["bench", "--suite", "dynamic", "--results", "tests"],
     "semvo bench: error: tests: is a folder; the results need a file name (e.g. RESULTS.md)"),
])
def test_errors_are_one_line_with_exit_code_1(args, message):
    result = run_cli(*args)
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    assert result.stderr.strip().splitlines() == [message]




def test_bench_help_names_both_suites_and_their_options():
    result = run_cli("bench", "--help")
    assert result.returncode == 0
    for option in ("--suite NAME", "--seeds SEED", "--resolution WxH", "--ransac-seeds SEED", "--results"):
        assert option in result.stdout
    assert "agent density 0, 1, 2, 4 and campus-crowd" in " ".join(result.stdout.split())


def test_every_command_has_a_handler():
    parser, handlers = build_parser()
    listed = re.findall(r"^    ([a-z-]+)(?:  |\n)", parser.format_help(), flags=re.MULTILINE)
    assert len(listed) == 15 and list(handlers) == listed  # in the order `semvo --help` lists them


def test_eval_hands_every_word_to_evals_own_parser(capsys):
    """`semvo eval` is eval's command line: its help, its options in any order, its errors."""
    with pytest.raises(SystemExit) as exit_info:
        main(["eval", "--help"])
    assert exit_info.value.code == 0 and "usage: semvo eval [-h] [--gt GT]" in capsys.readouterr().out
    assert main(["eval", "--gt", "no/such/gt.txt", "no/such/run"]) == 1
    assert main(["-q", "eval", "no/such/run"]) == 1  # semvo's own -q before the command
    assert "semvo eval: error: no/such/run: trajectory file not found" in capsys.readouterr().err
