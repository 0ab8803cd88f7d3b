"""`semvo run` end to end: the run folder, config round trip, failures that keep partial output."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from sequence_factory import texture_panorama

from semvo.io import read_trajectory
from semvo.sim.cylinder import write_cylinder_sequence

REPO_ROOT = Path(__file__).resolve().parents[2]
CALIB_640 = REPO_ROOT / "sequences" / "calib" / "semvo_pal_640x480.yaml"
FRAMES = 40


def semvo(*args) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "semvo.cli", *map(str, args)], capture_output=True, text=True, cwd=REPO_ROOT
    )


@pytest.fixture(scope="module")
def sequence(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("run")
    return write_cylinder_sequence(
        texture_panorama(root / "pano.png", seed=3),
        CALIB_640,
        root / "seq",
        frames=FRAMES,
        radius_m=12.0,
        seed=1,
    )


def test_run_writes_a_complete_run_folder(sequence, tmp_path):
    result = semvo("run", sequence, "--out", tmp_path / "run", "-q")
    assert result.returncode == 0, result.stderr
    run = tmp_path / "run"
    for name in ("trajectory.txt", "keyframes.txt", "stats.csv", "config.yaml", "summary.json"):
        assert (run / name).is_file(), name
    times = np.loadtxt(sequence / "times.txt")
    trajectory = read_trajectory(run / "trajectory.txt")
    assert set(trajectory.timestamps) <= set(times)
    rows = (run / "stats.csv").read_text().splitlines()
    assert rows[0] == "frame,t,tracked,inliers,rejected_by_semantics,keyframe,lost,segment,time_ms"
    assert len(rows) == FRAMES + 1
    lost = [int(row.split(",")[6]) for row in rows[1:]]
    assert len(trajectory) == lost.count(0)
    summary = json.loads((run / "summary.json").read_text())
    assert summary["frames"] == FRAMES and summary["status"] == "ok" and summary["semantics"] == "none"
    assert summary["tracked_fraction"] >= 0.9 and summary["ape_trans_rmse_pct"] < 3.0
    assert "ape_trans_rmse_pct" in result.stdout


def test_resolved_config_runs_again_identically(sequence, tmp_path):
    assert semvo("run", sequence, "--out", tmp_path / "a", "-q").returncode == 0
    again = semvo("run", sequence, "--out", tmp_path / "b", "--config", tmp_path / "a" / "config.yaml", "-q")
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "a" / "trajectory.txt").read_text() == (tmp_path / "b" / "trajectory.txt").read_text()


def test_a_failure_halfway_keeps_a_valid_partial_run(sequence, tmp_path):
    broken = shutil.copytree(sequence, tmp_path / "broken")
    (broken / "images" / "000025.png").write_bytes(b"truncated")
    result = semvo("run", broken, "--out", tmp_path / "run", "-q")
    assert result.returncode == 1
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr
    assert "000025.png: cannot read the image" in result.stderr and "partial results kept" in result.stderr
    run = tmp_path / "run"
    assert len((run / "stats.csv").read_text().splitlines()) == 25 + 1
    assert 15 <= len(read_trajectory(run / "trajectory.txt")) <= 25
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "failed" and "000025.png" in summary["error"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--semantics", "gt"], "needs a semantics/ folder"),
        (["--semantics", "swaftnet"], "not available yet"),
        (["--semantics", "files"], "needs --semantics-dir"),
        (["--preset", "turbo"], "unknown preset 'turbo'"),
    ],
)
def test_bad_options_are_one_line_errors(sequence, tmp_path, args, message):
    result = semvo("run", sequence, "--out", tmp_path / "run", "-q", *args)
    assert result.returncode == 1 and message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    # refused before the run: no run folder, and no claim of partial results
    assert "partial results" not in result.stderr and not (tmp_path / "run").exists()


@pytest.mark.parametrize("max_frames", ["0", "-3"])
def test_max_frames_below_one_is_an_error_not_an_empty_run(sequence, tmp_path, max_frames):
    result = semvo("run", sequence, "--out", tmp_path / "run", "-q", "--max-frames", max_frames)
    assert result.returncode == 1 and f"--max-frames must be at least 1, got {max_frames}" in result.stderr
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("out", ["a_file", "a_file/run"])
def test_a_file_in_the_way_of_the_run_folder_is_a_one_line_error(sequence, tmp_path, out):
    (tmp_path / "a_file").write_text("not a folder")
    result = semvo("run", sequence, "--out", tmp_path / out, "-q")
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert f"{tmp_path / 'a_file'} is a file, not a folder" in result.stderr


def test_a_threshold_the_camera_cannot_take_is_refused_before_the_run_folder(sequence, tmp_path):
    (tmp_path / "c.yaml").write_text("tracking:\n  ransac_threshold_px: 5000\n")
    result = semvo("run", sequence, "--out", tmp_path / "run", "--config", tmp_path / "c.yaml", "-q")
    assert result.returncode == 1 and "it must stay below 90 deg" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not (tmp_path / "run").exists()


def test_a_live_viewer_without_a_display_is_refused_before_the_run_folder(sequence, tmp_path):
    env = {key: value for key, value in os.environ.items() if key not in ("DISPLAY", "WAYLAND_DISPLAY")}
    command = [sys.executable, "-m", "semvo.cli", "run", str(sequence), "--rerun", "--out", tmp_path / "run"]
    result = subprocess.run(command, capture_output=True, text=True, cwd=REPO_ROOT, env=env)
    assert result.returncode == 1 and "no display for a live rerun viewer" in result.stderr
    assert "partial results" not in result.stderr and not (tmp_path / "run").exists()


def test_a_mask_leaving_too_little_image_to_track_is_a_one_line_error(sequence, tmp_path):
    masked = shutil.copytree(sequence, tmp_path / "masked")
    mask = np.zeros((480, 640), np.uint8)
    mask[237:243, 477:483] = 255  # inside the annulus (r = 160 px), but gone after the detector's margin
    cv2.imwrite(str(masked / "mask.png"), mask)
    result = semvo("run", masked, "--out", tmp_path / "run", "-q")
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert "too little image to detect corners in" in result.stderr and not (tmp_path / "run").exists()


def test_compare_without_the_label_source_is_refused_before_any_run(sequence, tmp_path):
    result = semvo("compare", sequence, "--out", tmp_path / "cmp", "-q")  # gt labels, but it has none
    assert result.returncode == 1 and "--semantics gt needs a semantics/ folder" in result.stderr
    assert not (tmp_path / "cmp").exists()


def test_misspelled_config_key_is_an_error(sequence, tmp_path):
    (tmp_path / "c.yaml").write_text("tracking:\n  min_inlier: 5\n")
    result = semvo("run", sequence, "--out", tmp_path / "run", "--config", tmp_path / "c.yaml")
    assert result.returncode == 1 and "unknown key(s) min_inlier" in result.stderr


def test_out_of_range_config_value_is_a_one_line_error(sequence, tmp_path):
    (tmp_path / "c.yaml").write_text("detector:\n  max_features: 0\n")
    result = semvo("run", sequence, "--out", tmp_path / "run", "--config", tmp_path / "c.yaml")
    assert result.returncode == 1 and "c.yaml.detector: max_features must be >= 1" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_a_failing_last_adjustment_still_writes_the_poses(sequence, tmp_path, monkeypatch):
    """The keyframe adjustment still pending after the last frame is applied by the runner;
    when that fails, the run is marked crashed and every pose estimated so far is kept."""
    import semvo.runner as runner
    from semvo.backend import WindowProblem
    from semvo.backend.solver import InlineSolver
    from semvo.config import make_config
    from semvo.io import Sequence

    collects = []

    class Counting(InlineSolver):
        fail_at = None

        def collect(self, ticket):
            if not isinstance(ticket.problem, WindowProblem):  # frames posed again: they work
                return super().collect(ticket)
            collects.append(ticket)
            if len(collects) == self.fail_at:
                raise RuntimeError("the solver broke")
            return super().collect(ticket)

    monkeypatch.setattr(runner, "ProcessSolver", Counting)
    config = make_config("default", {"keyframes": {"adjust_delay_frames": 50}})
    runner.run_sequence(Sequence(sequence), config, tmp_path / "ok", quiet=True)
    Counting.fail_at, total = len(collects), len(collects)
    collects.clear()
    with pytest.raises(RuntimeError, match="the solver broke"):
        runner.run_sequence(Sequence(sequence), config, tmp_path / "run", quiet=True)
    assert len(collects) == total
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "crashed" and "the solver broke" in summary["error"]
    kept = read_trajectory(tmp_path / "run" / "trajectory.txt")
    assert len(kept) == len(read_trajectory(tmp_path / "ok" / "trajectory.txt"))


def test_the_evaluation_behind_the_summary_is_kept(sequence, tmp_path):
    """run_and_evaluate keeps the whole evaluation that the summary's accuracy figures come
    from, so that a suite's report need not evaluate the run again."""
    from semvo.config import make_config
    from semvo.io import Sequence
    from semvo.runner import evaluate_run, run_and_evaluate

    result = run_and_evaluate(Sequence(sequence), make_config(), tmp_path / "run", quiet=True)
    assert result.metrics == evaluate_run(tmp_path / "run", sequence / "groundtruth.txt")
    assert result.summary == json.loads((tmp_path / "run" / "summary.json").read_text())
    assert result.summary["ape_trans_rmse_pct"] == result.metrics["ape_trans_rmse_pct"]
    assert "jerk_rms" in result.metrics and "jerk_rms" not in result.summary


def test_a_full_disk_is_one_line_naming_the_file_and_leaves_no_empty_summary(sequence, tmp_path, monkeypatch,
                                                                               capsys):
    """The disk fills up when summary.json is written: one line naming it, exit 1, and no
    summary.json of 0 bytes (nor a temporary file) in the run folder."""
    import errno

    from semvo.cli import main

    real_fsync = os.fsync

    def full_at_the_summary(fd):
        if "summary.json" in os.readlink(f"/proc/self/fd/{fd}"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", full_at_the_summary)
    run = tmp_path / "run"
    assert main(["run", str(sequence), "--out", str(run), "--max-frames", "10", "-q"]) == 1
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and f"{run / 'summary.json'}: No space left on device" in error
    assert not (run / "summary.json").exists()
    assert sorted(entry.name for entry in run.iterdir()) == [
        "config.yaml", "keyframes.txt", "stats.csv", "trajectory.txt"]


def test_ground_truth_on_another_clock_keeps_the_run_and_warns(sequence, tmp_path):
    """Ground truth 100 s after the images' times matches no frame: the evaluation fails, the
    run does not. Its results are kept, summary.json says why there are no accuracy figures,
    and `semvo run` warns in one line and exits 0."""
    shifted = shutil.copytree(sequence, tmp_path / "shifted")
    rows = np.loadtxt(sequence / "groundtruth.txt")
    rows[:, 0] += 100.0
    np.savetxt(shifted / "groundtruth.txt", rows, fmt="%.9f")
    result = semvo("run", shifted, "--out", tmp_path / "run", "-q")
    assert result.returncode == 0, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr
    assert "no matching timestamps" in result.stderr and str(tmp_path / "run") in result.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["ape_trans_rmse_pct"] is None
    assert "no matching timestamps" in summary["evaluation_error"]
    assert len(read_trajectory(tmp_path / "run" / "trajectory.txt")) >= 0.9 * FRAMES


def test_a_run_into_a_folder_that_holds_files_is_refused_unless_overwrite(sequence, tmp_path):
    run = tmp_path / "run"
    assert semvo("run", sequence, "--out", run, "--max-frames", 10, "-q").returncode == 0
    (run / "run.rrd").write_text("a recording of the old run")
    before = {entry.name: entry.read_bytes() for entry in run.iterdir()}
    again = semvo("run", sequence, "--out", run, "--max-frames", 12, "-q")
    assert again.returncode == 1 and len(again.stderr.strip().splitlines()) == 1
    assert f"{run}: the folder exists and is not empty" in again.stderr and "--overwrite" in again.stderr
    assert {entry.name: entry.read_bytes() for entry in run.iterdir()} == before
    replaced = semvo("run", sequence, "--out", run, "--max-frames", 12, "--overwrite", "-q")
    assert replaced.returncode == 0, replaced.stderr
    assert not (run / "run.rrd").exists(), "a file of the old run stayed"
    assert sorted(entry.name for entry in run.iterdir()) == [
        "config.yaml", "keyframes.txt", "stats.csv", "summary.json", "trajectory.txt"]
    assert json.loads((run / "summary.json").read_text())["frames"] == 12


def test_overwrite_replaces_only_a_run_folder(sequence, tmp_path):
    (tmp_path / "notes.txt").write_text("not a run")
    result = semvo("run", sequence, "--out", tmp_path, "--overwrite", "-q")
    assert result.returncode == 1 and "holds no run" in result.stderr
    assert (tmp_path / "notes.txt").read_text() == "not a run"


def test_a_second_run_into_a_locked_folder_is_refused(sequence, tmp_path):
    """While a run writes into its folder (flock on RUN_DIR/.lock), another is refused in one
    line naming the folder, and the folder is left to the first."""
    import fcntl

    run = tmp_path / "run"
    run.mkdir()
    with open(run / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        lock.write("4242\n")
        lock.flush()
        result = semvo("run", sequence, "--out", run, "--overwrite", "-q")
    assert result.returncode == 1 and len(result.stderr.strip().splitlines()) == 1
    assert f"{run}: another semvo process (pid 4242) is writing into this folder" in result.stderr
    assert [entry.name for entry in run.iterdir()] == [".lock"]


@pytest.mark.parametrize("inside", [".", "runs/a"])
def test_a_run_folder_inside_the_sequence_is_refused(sequence, tmp_path, inside):
    copy = shutil.copytree(sequence, tmp_path / "seq")
    result = semvo("run", copy, "--out", copy / inside, "-q")
    assert result.returncode == 1 and "inside the sequence" in result.stderr
    assert not (copy / "runs").exists() and not (copy / "config.yaml").exists()


SAMPLE = REPO_ROOT / "sequences" / "sample"


def _children(pid: int) -> list[int]:
    """The ids of the processes whose parent is `pid` (from /proc)."""
    children = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            parent = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):  # the process ended while being read
            continue
        if parent == pid:
            children.append(int(stat.parent.name))
    return children


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _start_run_and_wait_for_poses(out: Path) -> tuple[subprocess.Popen, list[int]]:
    """`semvo run` on the sample, once its checkpoint holds 10 poses; with its worker's pid."""
    process = subprocess.Popen(
        [sys.executable, "-m", "semvo.cli", "run", str(SAMPLE), "--out", str(out), "-q"],
        cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    deadline = time.monotonic() + 120
    trajectory = out / "trajectory.txt"
    while not (trajectory.is_file() and len(trajectory.read_text().splitlines()) >= 10):
        assert process.poll() is None and time.monotonic() < deadline, process.communicate()
        time.sleep(0.05)
    assert not (out / "summary.json").exists(), "the run ended before it could be killed"
    return process, _children(process.pid)


@pytest.mark.slow
def test_sigterm_ends_a_run_as_ctrl_c_does(tmp_path):
    out = tmp_path / "run"
    process, workers = _start_run_and_wait_for_poses(out)
    assert workers, "the bundle adjustments' worker runs beside the odometry"
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 128 + signal.SIGTERM and "Traceback" not in stderr
    assert stderr.strip() == "semvo run: terminated (SIGTERM)"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and "SIGTERM" in summary["error"] and summary["frames"] < 100
    assert len(read_trajectory(out / "trajectory.txt")) >= 10
    assert len((out / "stats.csv").read_text().splitlines()) == summary["frames"] + 1
    assert not (out / ".lock").exists()
    assert not any(_alive(pid) for pid in workers)


@pytest.mark.slow
def test_sigkill_leaves_the_poses_so_far_and_no_worker(tmp_path):
    out = tmp_path / "run"
    process, workers = _start_run_and_wait_for_poses(out)
    assert workers
    process.kill()
    process.communicate(timeout=60)
    deadline = time.monotonic() + 10
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(pid) for pid in workers), "the worker outlived the killed run"
    # what was settled is there, whole: the checkpointed poses, the stats rows, the configuration
    assert len(read_trajectory(out / "trajectory.txt")) >= 10
    assert len(read_trajectory(out / "keyframes.txt")) >= 2
    assert len((out / "stats.csv").read_text().splitlines()) >= 10
    assert (out / "config.yaml").is_file() and not (out / "summary.json").exists()
    # the kernel dropped the killed run's lock: the folder can take a new run
    again = semvo("run", SAMPLE, "--out", out, "--overwrite", "--max-frames", 5, "-q")
    assert again.returncode == 0, again.stderr
