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
        "8909c7c58d8051860af440e50cd85b8a8ed674c173966f36c1d749ee8a16df17",
        "94644a66f5958a9a2659429b06d3d6771354e966f3de0b5304b1a2f165f028de",
    ),
    ("none", 1): (
        "14733f9814002215999d8461e6ae8491871d920115513397cd710e17909ccfba",
        "cc483896552813a56cc5272bc46cb26e08f9317e2eafc04089788ab446ab2e33",
    ),
    ("gt", 0): (
        "6b2f8a89db48281268496aa826d9a8a6cd287a32ac1f6d602c36a0fcc743b103",
        "46fbd65d058975a0f41f002df3ab6524785fe7d68d5b10e2b06d552a629be717",
    ),
    ("gt", 1): (
        "18d4ec3c48ed98b2614fedb826bd75bd601c80fa1b34fdb91f7ed69d2fe7499c",
        "2d3511665b6347da9598c9905acb8e06098ca58d49852f7b5b5957696defebd3",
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
