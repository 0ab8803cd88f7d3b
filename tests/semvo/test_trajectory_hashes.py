"""The bundled sample's trajectories, pinned byte for byte.

A move of code must not change a single pose: this test holds the sha256 of `trajectory.txt` and
`keyframes.txt` of `sequences/sample` without semantics and with the ground-truth labels, for two
RANSAC seeds, with the bundle adjustments solved in a worker process (as `semvo run` does) and in
the odometry's own process (the same result by construction, see semvo.backend.solver).

A change that alters the odometry's results on purpose updates these hashes in the same commit
and says why in its message.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from eval.trajectory_io import write_tum
from semvo.backend.solver import InlineSolver
from semvo.config import make_config, with_semantics
from semvo.io import Sequence
from semvo.odometry import Odometry
from semvo.runner import run_sequence
from semvo.semantics_source import label_reader

SAMPLE = Path(__file__).resolve().parents[2] / "sequences" / "sample"

# (semantics, RANSAC seed) -> (sha256 of trajectory.txt, sha256 of keyframes.txt)
EXPECTED = {
    ("none", 0): (
        "ca4751107784a09018b0655159b53c56a0add790b11afb33d363ae9ea353da7c",
        "cd95e1b8cc531095c06849aeb920cfb905a0893d8055f0d168a5211d915f6e1c",
    ),
    ("none", 1): (
        "d09617f0d69aa00dd557c8fa105ce4ead98434603108c4f55ddce708a1e823dd",
        "a3ac267bc5d4ef30277bccb0f22ce4029e695bd41c3bfeb226ac5d82b2aca796",
    ),
    ("gt", 0): (
        "4c5d740ba8dbf900d81ef2f3c42178472329821510dd45ae946ed77fadfe50d5",
        "072dbcc2aad75a15e96b0a065e89631a9ad6903aaef7e76a2cac8e6f6c379b86",
    ),
    ("gt", 1): (
        "b2c02ba08bdd595c55f96189033dcb45896b31807f44814e6a2f32223aaf4ac0",
        "eb5fb1db544d5eb347b6c3a20eefef2edf54df7a18e5309ee7fc8521d7672a69",
    ),
}


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _config(semantics: str, ransac_seed: int):
    config = make_config("default", {"seed": ransac_seed})
    return with_semantics(config, semantics) if semantics != "none" else config


def _run_in_process(sequence: Sequence, config, out: Path) -> Path:
    """The loop of `semvo run` without its decoding thread, with the solver in this process."""
    out.mkdir(parents=True)
    labels = label_reader(sequence, config.semantics)
    solver = InlineSolver()
    odometry = Odometry(config, sequence.camera, classes=sequence.classes, solver=solver)
    for index in range(len(sequence)):
        frame = sequence.frame(index, semantics=False)
        frame.semantics = labels(index) if labels is not None else None
        odometry.step(frame)  # unprepared frames: the tracker measures the rotation itself
    odometry.finish()
    solver.close()
    result = odometry.result()
    write_tum(out / "trajectory.txt", result.timestamps, result.poses_T_world_cam)
    write_tum(out / "keyframes.txt", result.keyframe_timestamps, result.keyframe_poses_T_world_cam)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["worker", "in-process"])
@pytest.mark.parametrize(("semantics", "ransac_seed"), sorted(EXPECTED))
def test_sample_trajectories_are_unchanged(tmp_path, solver, semantics, ransac_seed):
    sequence = Sequence(SAMPLE)
    config = _config(semantics, ransac_seed)
    if solver == "worker":
        run_dir = tmp_path / "run"
        run_sequence(sequence, config, run_dir, quiet=True)
    else:
        run_dir = _run_in_process(sequence, config, tmp_path / "run")
    hashes = (_sha256(run_dir / "trajectory.txt"), _sha256(run_dir / "keyframes.txt"))
    assert hashes == EXPECTED[(semantics, ransac_seed)]
