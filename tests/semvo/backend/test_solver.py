"""Where the window bundle adjustment runs must never change what it computes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from semvo.backend import WindowConfig, WindowProblem, optimize_window
from semvo.backend.solver import InlineSolver, ProcessSolver, _pack_problem, _unpack_problem


def _problem(sim, rng) -> WindowProblem:
    scene = sim.make_scene(rng, n_keyframes=8, n_landmarks=200, views_per_landmark=4, outlier_fraction=0.1)
    fixed = {0, 1}
    initial = sim.perturb_poses(rng, scene.poses_T_world_cam, trans_m=0.05, rot_deg=1.0, skip=fixed)
    # gtsam hands poses back Fortran-ordered, the odometry feeds them in again: mix both layouts
    initial = {k: (np.asfortranarray(T) if k % 2 else T) for k, T in initial.items()}
    points = {j: p + rng.normal(size=3) * 0.1 for j, p in scene.points_world.items()}
    return WindowProblem(initial, fixed, points, scene.observations, linearized_keyframes={0})


def _assert_identical(first, second) -> None:
    assert first.poses_T_world_cam.keys() == second.poses_T_world_cam.keys()
    for kf_id, T in first.poses_T_world_cam.items():
        assert np.array_equal(T, second.poses_T_world_cam[kf_id])
    assert list(first.points_world) == list(second.points_world)
    for lm_id, point in first.points_world.items():
        assert np.array_equal(point, second.points_world[lm_id])
    for name in ("outlier_observations", "angular_errors_rad", "used_observations"):
        assert np.array_equal(getattr(first, name), getattr(second, name)), name
    assert (first.initial_error, first.final_error, first.iterations, first.ok) == (
        second.initial_error, second.final_error, second.iterations, second.ok
    )


def test_packing_a_problem_keeps_every_value_and_layout(sim, rng):
    problem = _problem(sim, rng)
    unpacked = _unpack_problem(_pack_problem(problem))
    _assert_identical(optimize_window(problem), optimize_window(unpacked))
    for kf_id, T in problem.poses_T_world_cam.items():
        assert unpacked.poses_T_world_cam[kf_id].flags.f_contiguous == T.flags.f_contiguous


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
        solver._process.kill()  # mid-job
        _assert_identical(solver.collect(ticket), expected)
        later = solver.submit(problem, WindowConfig())
        assert not later.remote
        _assert_identical(solver.collect(later), expected)


def test_one_problem_at_a_time(sim, rng):
    problem = _problem(sim, rng)
    with ProcessSolver() as solver:
        solver.wait_ready(timeout_s=60.0)
        ticket = solver.submit(problem, WindowConfig())
        with pytest.raises(RuntimeError, match="collect"):
            solver.submit(problem, WindowConfig())
        solver.collect(ticket)
