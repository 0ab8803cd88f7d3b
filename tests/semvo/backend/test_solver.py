"""Where the window bundle adjustment runs must never change what it computes."""

from __future__ import annotations

import dataclasses
import os
import signal

import numpy as np
import pytest

from semvo.backend import WindowConfig, WindowProblem, optimize_window
from semvo.backend.repose import ReposeJob, run_repose_job
from semvo.backend.solver import InlineSolver, ProcessSolver, pack_problem, unpack_problem
from semvo.geometry import make_transform, so3_exp


def _problem(sim, rng) -> WindowProblem:
    scene = sim.make_scene(rng, n_keyframes=8, n_landmarks=200, views_per_landmark=4, outlier_fraction=0.1)
    fixed = {0, 1}
    initial = sim.perturb_poses(rng, scene.poses_T_world_cam, trans_m=0.05, rot_deg=1.0, skip=fixed)
    # gtsam hands poses back Fortran-ordered, the odometry feeds them in again: mix both layouts
    initial = {k: (np.asfortranarray(T) if k % 2 else T) for k, T in initial.items()}
    points = {j: p + rng.normal(size=3) * 0.1 for j, p in scene.points_world.items()}
    return WindowProblem(initial, fixed, points, scene.observations, linearized_keyframes={0})


def _assert_identical(first, second) -> None:
    assert first.poses_T_seg_cam.keys() == second.poses_T_seg_cam.keys()
    for kf_id, T in first.poses_T_seg_cam.items():
        assert np.array_equal(T, second.poses_T_seg_cam[kf_id])
    assert list(first.points_seg) == list(second.points_seg)
    for lm_id, point in first.points_seg.items():
        assert np.array_equal(point, second.points_seg[lm_id])
    for name in ("outlier_observations", "angular_errors_rad", "used_observations"):
        assert np.array_equal(getattr(first, name), getattr(second, name)), name
    assert (first.initial_error, first.final_error, first.iterations, first.ok) == (
        second.initial_error, second.final_error, second.iterations, second.ok
    )


def test_packing_a_problem_keeps_every_value_and_layout(sim, rng):
    problem = _problem(sim, rng)
    unpacked = unpack_problem(pack_problem(problem))
    _assert_identical(optimize_window(problem), optimize_window(unpacked))
    for kf_id, T in problem.poses_T_seg_cam.items():
        assert unpacked.poses_T_seg_cam[kf_id].flags.f_contiguous == T.flags.f_contiguous


def test_the_worker_process_gives_bit_identical_results(sim, rng):
    problems = [_problem(sim, rng) for _ in range(3)]
    config = WindowConfig(max_iterations=5)
    inline = InlineSolver()
    expected = [inline.collect(inline.submit(problem, config)) for problem in problems]
    with ProcessSolver() as solver:
        solver.wait_ready(timeout_s=60.0)
        for problem, wanted in zip(problems, expected, strict=True):
            ticket = solver.submit(problem, config)
            assert ticket.remote
            _assert_identical(solver.collect(ticket), wanted)


def test_the_worker_raises_what_optimize_window_raises(sim, rng):
    problem = dataclasses.replace(_problem(sim, rng), fixed_keyframes={0})  # no scale held
    with pytest.raises(ValueError, match="gauge"):
        optimize_window(problem)
    with ProcessSolver() as solver:
        solver.wait_ready(timeout_s=60.0)
        ticket = solver.submit(problem, WindowConfig())
        assert ticket.remote
        with pytest.raises(ValueError, match="gauge"):
            solver.collect(ticket)
        # and it goes on serving
        good = _problem(sim, rng)
        _assert_identical(solver.collect(solver.submit(good, WindowConfig())), optimize_window(good))


def test_a_dead_worker_is_replaced_by_solving_here(sim, rng):
    problem = _problem(sim, rng)
    expected = optimize_window(problem)
    with ProcessSolver() as solver:
        solver.wait_ready(timeout_s=60.0)
        ticket = solver.submit(problem, WindowConfig())
        os.kill(solver.worker_pid, signal.SIGKILL)  # mid-job
        _assert_identical(solver.collect(ticket), expected)
        later = solver.submit(problem, WindowConfig())
        assert not later.remote
        _assert_identical(solver.collect(later), expected)


def _repose_job(rng, frames: int = 4) -> tuple[ReposeJob, list[np.ndarray]]:
    """Frames seeing 80 landmarks all around, their starting poses off by about a degree; and
    their true T_seg_cam."""
    job, truths = ReposeJob(threshold_deg=0.5, min_inliers=10), []
    for _ in range(frames):
        T_seg_cam = make_transform(so3_exp(rng.normal(size=3) * 0.3), rng.normal(size=3))
        points = T_seg_cam[:3, 3] + rng.normal(size=(80, 3)) * 5.0
        directions = (points - T_seg_cam[:3, 3]) @ T_seg_cam[:3, :3]
        job.bearings_cam.append(directions / np.linalg.norm(directions, axis=1, keepdims=True))
        job.points_seg.append(points)
        offset = make_transform(so3_exp(rng.normal(size=3) * 0.01), rng.normal(size=3) * 0.01)
        # a start composed with a keyframe pose from gtsam is Fortran-ordered: mix both layouts
        start = T_seg_cam @ offset
        job.T_seg_cam.append(np.asfortranarray(start) if len(truths) % 2 else start)
        truths.append(T_seg_cam)
    return job, truths


def test_jobs_are_done_and_collected_in_the_order_submitted(sim, rng):
    problem, (job, _) = _problem(sim, rng), _repose_job(rng)
    expected_window, expected_poses = optimize_window(problem), run_repose_job(job)
    with ProcessSolver() as solver:
        solver.wait_ready(timeout_s=60.0)
        first = solver.submit(job)
        second = solver.submit(problem, WindowConfig())
        assert first.remote and second.remote
        with pytest.raises(RuntimeError, match="order"):
            solver.collect(second)
        poses = solver.collect(first)
        _assert_identical(solver.collect(second), expected_window)
    assert len(poses) == len(expected_poses)
    for got, wanted in zip(poses, expected_poses, strict=True):
        assert np.array_equal(got, wanted)


def test_a_dead_worker_hands_every_job_in_flight_back(sim, rng):
    problem, (job, _) = _problem(sim, rng), _repose_job(rng)
    with ProcessSolver() as solver:
        solver.wait_ready(timeout_s=60.0)
        first, second = solver.submit(job), solver.submit(problem, WindowConfig())
        os.kill(solver.worker_pid, signal.SIGKILL)
        for got, wanted in zip(solver.collect(first), run_repose_job(job), strict=True):
            assert np.array_equal(got, wanted)
        assert not second.remote
        _assert_identical(solver.collect(second), optimize_window(problem))


def test_a_repose_job_poses_each_frame_again(rng):
    job, truths = _repose_job(rng, frames=3)
    job.bearings_cam[2], job.points_seg[2] = job.bearings_cam[2][:5], job.points_seg[2][:5]  # too few
    posed = run_repose_job(job)
    assert posed[2] is None
    for k in range(2):
        assert np.allclose(posed[k], truths[k], atol=1e-6)
