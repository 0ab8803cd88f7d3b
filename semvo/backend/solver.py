"""Where the window bundle adjustments, and the re-posing of frames after them, run: in this
process, or in a worker process beside it.

gtsam holds the GIL while it solves, so a thread cannot overlap a bundle adjustment with
tracking; a second process can, on the second core. The odometry hands a job over with `submit`
(a `WindowProblem`, or a `ReposeJob`) and takes the result with `collect` at a point fixed by
frame counts (`KeyframeConfig.adjust_delay_frames`), so *when* the worker finishes never changes
*what* the odometry computes: both solvers give bit-identical results (same gtsam and numpy, same
float64 input), and a run gives the same trajectory with either.

`InlineSolver` computes on `collect`. `ProcessSolver` sends the job to its worker at `submit`;
jobs are done in the order submitted and must be collected in that order. A worker that is still
starting up, or that died, is bypassed by computing inline, which gives the same numbers.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
from collections import deque
from dataclasses import dataclass, fields

import numpy as np

from semvo.backend.repose import ReposeJob, run_repose_job
from semvo.backend.window import WindowConfig, WindowProblem, WindowResult, optimize_window

Job = WindowProblem | ReposeJob
JobResult = WindowResult | list[np.ndarray | None]


@dataclass
class Ticket:
    """A submitted job; `collect` it exactly once, in the order submitted."""

    problem: Job
    config: WindowConfig | None = None
    """The bundle adjustment's settings (a `WindowProblem`'s job)."""
    remote: bool = False
    """The worker has it (else `collect` computes it here)."""


def _compute(problem: Job, config: WindowConfig | None) -> JobResult:
    if isinstance(problem, ReposeJob):
        return run_repose_job(problem)
    return optimize_window(problem, config)


class InlineSolver:
    """Computes each job in this process when it is collected."""

    def submit(self, problem: Job, config: WindowConfig | None = None) -> Ticket:
        return Ticket(problem, config)

    def collect(self, ticket: Ticket) -> JobResult:
        """A `WindowResult` for a `WindowProblem`, `run_repose_job`'s list for a `ReposeJob`."""
        return _compute(ticket.problem, ticket.config)

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def pack_problem(problem: WindowProblem) -> dict:
    """The problem with its points and observations as a few arrays: pickling thousands of [3]
    arrays one by one would cost the tracking process several milliseconds per submission.
    Poses stay separate arrays: gtsam's are Fortran-ordered, and numpy's matrix products round
    differently on another memory layout, which would break bit-identity with `InlineSolver`."""
    observations = problem.observations
    count = len(observations)
    return {
        "poses_T_seg_cam": problem.poses_T_seg_cam,
        "point_ids": np.fromiter(problem.points_seg, np.int64, len(problem.points_seg)),
        "points": np.array(list(problem.points_seg.values()), dtype=float).reshape(-1, 3),
        "observation_kf": np.fromiter((o[0] for o in observations), np.int64, count),
        "observation_lm": np.fromiter((o[1] for o in observations), np.int64, count),
        "bearings": np.array([o[2] for o in observations], dtype=float).reshape(count, 3),
        "fixed_keyframes": problem.fixed_keyframes,
        "fixed_landmarks": problem.fixed_landmarks,
        "scale_pair": problem.scale_pair,
        "linearized_keyframes": problem.linearized_keyframes,
    }


def unpack_problem(packed: dict) -> WindowProblem:
    """The problem `pack_problem` packed, with the same values and array layouts."""
    return WindowProblem(
        poses_T_seg_cam=packed["poses_T_seg_cam"],
        fixed_keyframes=packed["fixed_keyframes"],
        points_seg=dict(zip(packed["point_ids"].tolist(), packed["points"], strict=True)),
        observations=list(
            zip(
                packed["observation_kf"].tolist(),
                packed["observation_lm"].tolist(),
                packed["bearings"],
                strict=True,
            )
        ),
        fixed_landmarks=packed["fixed_landmarks"],
        scale_pair=packed["scale_pair"],
        linearized_keyframes=packed["linearized_keyframes"],
    )


def _pack_result(result: WindowResult) -> dict:
    packed = {field.name: getattr(result, field.name) for field in fields(result)}
    points = packed.pop("points_seg")
    packed["point_ids"] = np.fromiter(points, np.int64, len(points))
    packed["points"] = np.array(list(points.values()), dtype=float).reshape(-1, 3)
    return packed


def _unpack_result(packed: dict) -> WindowResult:
    points = dict(zip(packed.pop("point_ids").tolist(), packed.pop("points"), strict=True))
    return WindowResult(points_seg=points, **packed)


def _pack_job(problem: Job):
    return problem if isinstance(problem, ReposeJob) else pack_problem(problem)


def _unpack_job(packed) -> Job:
    return packed if isinstance(packed, ReposeJob) else unpack_problem(packed)


def _pack_job_result(result: JobResult):
    return _pack_result(result) if isinstance(result, WindowResult) else result


def _unpack_job_result(packed) -> JobResult:
    return _unpack_result(packed) if isinstance(packed, dict) else packed


PR_SET_PDEATHSIG = 1
"""Linux prctl(2) option: the signal this process gets when the thread that created it ends."""


def _die_with_parent(parent_pid: int) -> bool:
    """Ask Linux to SIGKILL this worker when the odometry's process ends, however it ends
    (SIGKILL included); whether the parent still lives. Elsewhere the pipe's EOF ends the worker."""
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # no C library to call: the pipe's EOF still ends it
            pass
    # A parent that died before the request sends no signal: it must be seen here.
    return os.getppid() == parent_pid


def _serve(connection, parent_end, parent_pid: int) -> None:
    """The worker: compute what arrives until told to stop (None) or the pipe closes."""
    # The parent's end of the pipe came along with the fork: closed here, so that the pipe
    # reaches EOF (and the worker ends) once the parent's own copy is gone.
    parent_end.close()
    if not _die_with_parent(parent_pid):
        return
    # Ctrl-C reaches the whole process group: the odometry's process handles it (and still
    # collects the job in flight); the worker must not die of it halfway. SIGTERM ends it at
    # once, whatever handler the parent had installed before the fork.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    connection.send("ready")
    while True:
        try:
            job = connection.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        packed, config = job
        try:
            reply = ("ok", _pack_job_result(_compute(_unpack_job(packed), config)))
        except Exception as exc:  # handed back, raised where the odometry collects it
            reply = ("error", exc)
        connection.send(reply)


class ProcessSolver(InlineSolver):
    """Computes in one worker process, in the order submitted; collect in that order too.

    The jobs queue in the pipe, so keep at most one large one in flight with small ones
    (the odometry: a window problem and a re-pose job): a worker blocked on sending a large
    reply while this process is blocked on sending a large job would wait for ever.

    The worker starts at construction: forked on Linux (milliseconds; construct the solver
    before starting threads of your own, such as a prefetch thread), spawned elsewhere (a
    second or so). Problems submitted before it reports ready, or when it cannot start (inside
    a daemonic process), are solved inline. The caller owns it: `close()` it, or use `with`.
    """

    def __init__(self) -> None:
        # fork on Linux: a start in milliseconds, without importing the caller's main module
        # again (macOS's system libraries are not fork-safe; Windows has no fork)
        context = multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")
        self._connection, child = context.Pipe()
        self._process = context.Process(
            target=_serve, args=(child, self._connection, os.getpid()), daemon=True, name="semvo-window"
        )
        self._ready = False
        self._failed = False
        try:
            self._process.start()
        except (OSError, AssertionError):  # AssertionError: inside a daemonic process (a Pool's)
            self._failed = True
        child.close()
        self._in_flight: deque[Ticket] = deque()

    def wait_ready(self, timeout_s: float) -> bool:
        """Wait up to `timeout_s` for the worker to start; whether it runs."""
        return self._worker_ready(timeout_s)

    @property
    def worker_pid(self) -> int | None:
        """The worker process's id (None when it could not start), to watch or stop it from outside."""
        return self._process.pid

    def _worker_ready(self, timeout_s: float = 0.0) -> bool:
        if self._failed:
            return False
        if not self._ready:
            try:
                if not self._connection.poll(timeout_s):
                    return False
                if self._connection.recv() != "ready":
                    raise EOFError
            except (EOFError, OSError):
                self._failed = True
                return False
            self._ready = True
        return True

    def submit(self, problem: Job, config: WindowConfig | None = None) -> Ticket:
        if self._worker_ready():
            try:
                self._connection.send((_pack_job(problem), config))
                ticket = Ticket(problem, config, remote=True)
                self._in_flight.append(ticket)
                return ticket
            except (OSError, ValueError):
                self._give_up()
        return Ticket(problem, config)

    def collect(self, ticket: Ticket) -> JobResult:
        if not ticket.remote:
            return super().collect(ticket)
        if not self._in_flight or self._in_flight[0] is not ticket:
            raise RuntimeError("ProcessSolver: collect jobs in the order they were submitted")
        try:
            status, payload = self._connection.recv()
        except (EOFError, OSError):  # the worker died: the same numbers, computed here
            self._give_up()
            return super().collect(ticket)
        # (interrupted in recv, e.g. by Ctrl-C, it stays in flight: close() then takes the reply)
        self._in_flight.popleft()
        if status == "error":
            raise payload
        return _unpack_job_result(payload)

    def _give_up(self) -> None:
        """The worker is gone: every job in flight, and every later one, is computed here."""
        self._failed = True
        for ticket in self._in_flight:
            ticket.remote = False
        self._in_flight.clear()

    def close(self) -> None:
        if self._process.is_alive():
            try:
                for _ in range(len(self._in_flight)):
                    self._connection.recv()
                self._in_flight.clear()
                self._connection.send(None)
            except (EOFError, OSError):
                pass
            self._process.join(timeout=5.0)
            if self._process.is_alive():
                self._process.terminate()
        self._connection.close()
