"""`semvo run`: stream a sequence through the odometry into a run folder that survives failures.

RUN_DIR holds config.yaml (written first), stats.csv (a row per frame once it is settled,
flushed as it goes), trajectory.txt and keyframes.txt (TUM, T_world_cam), summary.json (at the
end). While the run goes, trajectory.txt and keyframes.txt hold the poses as estimated so far
(`Checkpoints`, every second or so: without the pose graph's refinement), so that a killed
run leaves them; at the end they are replaced by the refined trajectory. When the run fails
halfway (bad input, Ctrl-C, SIGTERM), the poses estimated so far are still written and
summary.json says why it stopped. Every file written whole is replaced in one step
(`eval.files.write_text_atomically`), and the folder is locked while the run writes into it.
The run's results are written before the evaluation against the ground truth: an evaluation
that fails (`eval` raises EvalError) leaves the run as it is, with the reason in summary.json's
`evaluation_error`.
"""

from __future__ import annotations

import csv
import json
import logging
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from tqdm import tqdm

from eval.errors import EvalError
from eval.files import write_text_atomically
from eval.trajectory_io import write_tum
from semvo import __version__
from semvo.backend.solver import InlineSolver, ProcessSolver
from semvo.config import OdometryConfig, SemanticsMode
from semvo.config_io import save
from semvo.errors import SemvoError, SequenceError, describe_error
from semvo.io.output import LOCK_NAME, FolderLock, OutputError, make_folder
from semvo.io.prefetch import prefetch_frames
from semvo.io.source import FrameSource
from semvo.odometry import FrameStats, Odometry, OdometryResult
from semvo.semantics_source import label_reader

STATS_COLUMNS = [name for name in FrameStats.__dataclass_fields__]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RerunOptions:
    """Where to send the rerun log: a live viewer (`spawn`) and/or an .rrd file (`save_path`)."""

    spawn: bool = False
    save_path: Path | None = None
    every: int = 5
    """Images, features and landmarks every k-th frame (time series every frame)."""

    def open(self, sequence: FrameSource):
        from semvo.viz import RerunLogger

        logger = RerunLogger(
            sequence.camera,
            sequence.classes,
            spawn=self.spawn,
            save_path=self.save_path,
            every=self.every,
            recording_name=sequence.name,
        )
        groundtruth = sequence.groundtruth.poses_T_world_cam if sequence.groundtruth is not None else None
        logger.log_static(groundtruth)
        return logger


class RunFailed(SemvoError):
    """A run stopped on bad input or an OS error; its folder holds what was estimated until then."""

    def __init__(self, run_dir: Path, cause: SemvoError | OSError):
        self.run_dir, self.cause = run_dir, cause
        super().__init__(f"{describe_error(cause)} (partial results kept in {run_dir})")


class RunFolder:
    """The files of one run; each is complete and valid at any moment of the run.

    Opening one claims the folder: it is created with its parents, or must be empty, or, with
    `overwrite`, must hold an earlier run (its config.yaml), whose files are all removed first;
    and it is locked (`FolderLock`) until `close`, so that a second run into it is refused.
    `start` then writes config.yaml and opens stats.csv."""

    def __init__(self, path: Path, overwrite: bool = False):
        self.path = Path(path)
        self._created = not self.path.exists()
        make_folder(self.path)
        self._lock = FolderLock(self.path)
        try:
            self._clear(overwrite)
        except BaseException:
            self._lock.release()
            raise
        self._stats_file = None

    def _clear(self, overwrite: bool) -> None:
        """Refuse a folder holding anything, unless `overwrite` and it holds a run: remove it all."""
        entries = [entry for entry in self.path.iterdir() if entry.name != LOCK_NAME]
        if not entries:
            return
        if not overwrite:
            raise OutputError(f"{self.path}: the folder exists and is not empty (choose another --out, "
                              "or --overwrite to replace the run in it)")
        if not (self.path / "config.yaml").is_file():
            raise OutputError(f"{self.path}: --overwrite replaces a run folder, and this one holds no "
                              "run (no config.yaml): choose another --out")
        for entry in entries:
            try:
                if entry.is_dir() and not entry.is_symlink():
                    shutil.rmtree(entry)
                else:
                    entry.unlink()
            except OSError as exc:
                reason = describe_error(exc)
                raise OutputError(f"{entry}: cannot remove the old run's file: {reason}") from exc

    def start(self, config: OdometryConfig, sequence: FrameSource) -> None:
        """Write config.yaml (first, so that every run folder has it) and open stats.csv."""
        save(
            config,
            self.path / "config.yaml",
            header=f"# semvo {__version__} resolved configuration for {sequence.describe_origin()}\n",
        )
        self._stats_file = open(self.path / "stats.csv", "w", newline="")
        self._stats = csv.DictWriter(self._stats_file, fieldnames=STATS_COLUMNS)
        self._stats.writeheader()

    def add_stats(self, stats: FrameStats) -> None:
        self._stats.writerow(asdict(stats))
        self._stats_file.flush()

    def write_trajectories(self, result: OdometryResult) -> None:
        write_tum(self.path / "trajectory.txt", result.timestamps, result.poses_T_world_cam)
        write_tum(self.path / "keyframes.txt", result.keyframe_timestamps, result.keyframe_poses_T_world_cam)

    def write_summary(self, summary: dict) -> None:
        write_text_atomically(self.path / "summary.json", json.dumps(summary, indent=2) + "\n")

    def abandon(self) -> None:
        """Leave the folder before the run started: unlocked, and gone again if it was made here."""
        self.close()
        if self._created:
            try:
                self.path.rmdir()
            except OSError:  # something was put in it meanwhile: leave it
                pass

    def close(self) -> None:
        """Close stats.csv and unlock the folder."""
        if self._stats_file is not None:
            self._stats_file.close()
            self._stats_file = None
        self._lock.release()


CHECKPOINT_INTERVAL_S = 1.0
"""During a run, trajectory.txt and keyframes.txt are rewritten with the poses so far at most
this often (wall-clock seconds), so that a killed run leaves them behind."""

CHECKPOINT_TIME_SHARE = 0.05
"""...and they take at most this share of the run's time: a checkpoint of a long trajectory
takes longer, so they come more rarely."""


class Checkpoints:
    """When to write the poses estimated so far (`Odometry.poses_so_far`) into the run folder."""

    def __init__(self) -> None:
        self._next = time.perf_counter() + CHECKPOINT_INTERVAL_S

    def due(self) -> bool:
        return time.perf_counter() >= self._next

    def write(self, folder: RunFolder, odometry: Odometry) -> None:
        started = time.perf_counter()
        folder.write_trajectories(odometry.poses_so_far())
        took = time.perf_counter() - started
        self._next = time.perf_counter() + max(CHECKPOINT_INTERVAL_S, took / CHECKPOINT_TIME_SHARE)


def _check_apart(run_dir: Path, sequence: FrameSource) -> None:
    """OutputError when the run folder and the sequence folder would be one inside the other: a
    run must not write into its input, nor (with overwrite) remove it."""
    run, sequence_path = run_dir.resolve(), sequence.path.resolve()
    if run.is_relative_to(sequence_path):
        raise OutputError(f"{run_dir}: the run folder would be inside the sequence {sequence.path}; "
                          "choose an --out outside it")
    if sequence_path.is_relative_to(run):
        raise OutputError(f"{run_dir}: the run folder would hold the sequence {sequence.path}; "
                          "choose another --out")


def default_run_dir(sequence: FrameSource, root: Path = Path("runs")) -> Path:
    path = sequence.path.resolve()
    return root / f"{path.stem if path.is_file() else path.name}-{time.strftime('%Y%m%d-%H%M%S')}"


def evaluate_run(run_dir: Path, groundtruth: Path | None) -> dict:
    """eval's figures of a run folder (``eval.metrics.evaluate``): Sim3-aligned, 1-frame RPE,
    tracking figures from its stats.csv; without `groundtruth` only those that need none."""
    from eval.metrics import evaluate

    return evaluate(
        run_dir / "trajectory.txt", groundtruth, align="sim3", rpe_delta="1f", stats_csv=run_dir / "stats.csv"
    )


SUMMARY_ACCURACY_KEYS = (
    "ape_trans_rmse",
    "ape_trans_rmse_pct",
    "rpe_trans_rmse",
    "rpe_rot_rmse_deg",
    "velocity_err_std",
    "path_length_m",
)
"""The figures against ground truth that summary.json holds."""


@dataclass(frozen=True)
class RunResult:
    """What `run_and_evaluate` gives: the summary and, where it was computed, the evaluation."""

    summary: dict
    """summary.json's figures."""
    metrics: dict | None
    """``evaluate_run``'s figures against the sequence's ground truth; None without ground truth,
    with fewer than 3 tracked frames, or when the evaluation failed (then the summary's accuracy
    figures are None)."""
    evaluation_error: str | None = None
    """Why the evaluation against the ground truth failed (e.g. no time in common), else None."""


def _accuracy_against_groundtruth(run_dir: Path, sequence: FrameSource, tracked_frames: int) -> dict | None:
    """`evaluate_run` against the sequence's groundtruth.txt (a recording's, at its frame times,
    written into the run folder); None when there is none or fewer than 3 frames were tracked."""
    if sequence.groundtruth is None or tracked_frames < 3:
        return None
    return evaluate_run(run_dir, sequence.groundtruth_file(run_dir))


def _add_accuracy(summary: dict, run_dir: Path, sequence: FrameSource) -> tuple[dict | None, str | None]:
    """Evaluate the run against the sequence's ground truth into `summary`: its accuracy figures
    (None where there are none), and `evaluation_error` when eval could not evaluate it; returns
    (the evaluation, or None; why it failed, or None)."""
    evaluation_error = None
    try:
        metrics = _accuracy_against_groundtruth(run_dir, sequence, summary["tracked_frames"])
    except (EvalError, SequenceError) as exc:  # e.g. ground truth on another clock: the run stands
        metrics, evaluation_error = None, str(exc)
        log.warning(f"{run_dir}: the run is kept, but its evaluation failed: {exc}")
    if metrics is not None:
        summary.update({key: metrics.get(key) for key in SUMMARY_ACCURACY_KEYS})
    elif sequence.groundtruth is not None:
        summary.update({"ape_trans_rmse_pct": None, "rpe_trans_rmse": None})
    if evaluation_error is not None:
        summary["evaluation_error"] = evaluation_error
    return metrics, evaluation_error


def run_sequence(
    sequence: FrameSource,
    config: OdometryConfig,
    run_dir: Path,
    quiet: bool = False,
    max_frames: int | None = None,
    viewer: RerunOptions | None = None,
    progress_label: str | None = None,
    overwrite: bool = False,
) -> dict:
    """Run the odometry over `sequence` (a sequence folder or a recording, see semvo.io.source)
    into `run_dir`; returns the summary (also written).

    `run_dir` must be new or empty; with `overwrite` it may hold an earlier run, which is
    removed first (`RunFolder`). `viewer`: log to rerun (a live viewer and/or an .rrd file)
    while running. `progress_label`: the progress bar's text (default "semvo run NAME"), e.g.
    which of a suite's runs this is."""
    result = run_and_evaluate(sequence, config, run_dir, quiet, max_frames, viewer, progress_label, overwrite)
    return result.summary


def run_and_evaluate(
    sequence: FrameSource,
    config: OdometryConfig,
    run_dir: Path,
    quiet: bool = False,
    max_frames: int | None = None,
    viewer: RerunOptions | None = None,
    progress_label: str | None = None,
    overwrite: bool = False,
) -> RunResult:
    """`run_sequence`, keeping the full evaluation against ground truth that the summary's
    accuracy figures come from (a suite's report needs more of it)."""
    if config.semantics.mode is not SemanticsMode.NONE and config.semantics.mode is not None:
        labels = label_reader(sequence, config.semantics)
    else:
        labels = None
    run_dir = Path(run_dir)
    _check_apart(run_dir, sequence)
    # Before the prefetch thread starts: the worker is forked (see ProcessSolver).
    solver = ProcessSolver() if config.keyframes.adjust_delay_frames > 0 else InlineSolver()
    logger = folder = None
    try:
        # A refused run leaves no run folder behind: the configuration is checked before the
        # folder is claimed, and the folder claimed for the viewer's recording is abandoned
        # when the viewer is refused (no display).
        try:
            odometry = Odometry(config, sequence.camera, classes=sequence.classes, solver=solver)
        except ValueError as exc:  # e.g. a valid area (calibration and mask) too small to track in
            raise SequenceError(f"{sequence.path}: {exc}") from exc
        folder = RunFolder(run_dir, overwrite)
        logger = viewer.open(sequence) if viewer is not None else None
        folder.start(config, sequence)
    except BaseException:
        if logger is not None:
            logger.close()
        if folder is not None:
            folder.abandon()
        solver.close()
        raise
    try:
        # a stream's length is what its container says (a video may say 0): it only sizes the bar
        total = (len(sequence) if max_frames is None else min(len(sequence), max_frames)) or None
        status, error = "ok", None
        started = time.perf_counter()
        checkpoints = Checkpoints()
        try:
            frames = prefetch_frames(sequence, labels=labels, stop=max_frames, prepare=odometry.prepare)
            for frame in tqdm(
                frames, total=total, desc=progress_label or f"semvo run {sequence.name}", unit="frame",
                disable=quiet, leave=False,
            ):
                for row in odometry.step(frame):
                    folder.add_stats(row)
                if checkpoints.due():
                    checkpoints.write(folder, odometry)
                if logger is not None:
                    logger.log_frame(frame, odometry.last_info, odometry)
            odometry.finish()
        except (SemvoError, OSError, KeyboardInterrupt) as exc:  # bad input, a full disk, Ctrl-C, SIGTERM
            status, error = "failed", exc
        except Exception as exc:  # a bug: keep what was estimated, then let it surface
            status, error = "crashed", exc
        elapsed = time.perf_counter() - started
        if logger is not None:
            logger.close()
        for row in odometry.flush():
            folder.add_stats(row)
        try:
            odometry.finish()  # after a failure: the adjustment still pending, if it can be had
        except Exception as exc:  # keep what was estimated without it
            if error is None:
                status, error = "crashed", exc
        finally:
            solver.close()
        result = odometry.result()
        folder.write_trajectories(result)
        processed = odometry.frames_processed
        summary = {
            "sequence": str(sequence.path.resolve()),
            "source": sequence.origin(),
            "status": status,
            "frames": processed,
            "tracked_frames": int(len(result.timestamps)),
            "tracked_fraction": float(len(result.timestamps) / processed) if processed else 0.0,
            "keyframes": int(len(result.keyframe_timestamps)),
            "segments": len(odometry.segments),
            "fps": float(processed / elapsed) if elapsed > 0 else None,
            "semantics": config.semantics.mode.value,
        }
        if error is not None:
            summary["error"] = f"{type(error).__name__}: {error}"
        # The run's own results first: whatever the evaluation meets, they are in the folder.
        folder.write_summary(summary)
        metrics, evaluation_error = _add_accuracy(summary, run_dir, sequence)
        if sequence.groundtruth is not None:
            folder.write_summary(summary)
        if isinstance(error, SemvoError | OSError):
            raise RunFailed(run_dir, error) from error
        if error is not None:
            raise error
        return RunResult(summary, metrics, evaluation_error)
    finally:
        folder.close()

