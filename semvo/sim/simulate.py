"""Simulating one run: world, agents, motion and renderer from (scenario, seed), frames written
as they are rendered. `Simulation` is the library entry; `simulate_sequence` writes a folder."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from semvo.camera import Camera, OCamCamera, Panorama, PinholeCamera, load_calibration
from semvo.errors import SemvoError
from semvo.io import write_labels
from semvo.sim.motion import CameraMotion, forward_view_pose
from semvo.sim.render import Exposure, Renderer, RenderOutput
from semvo.sim.scenarios import Scenario
from semvo.sim.textures import build_atlas
from semvo.sim.traffic import spawn_agents
from semvo.sim.world import generate_world
from semvo.sim.writer import JPEG_QUALITY, SequenceWriter, write_frame_files, write_rgb

CALIB_DIR = Path(__file__).resolve().parents[2] / "sequences" / "calib"
BASE_CALIBRATION = "semvo_pal_1280x960.yaml"
PINHOLE_SIZE = (512, 256)
PINHOLE_HFOV_DEG = 90.0
GOLDEN_ANGLE = np.pi * (3.0 - np.sqrt(5.0))


def pal_camera(width: int, height: int) -> Camera:
    """semvo's PAL calibration at `width` x `height`: the shipped file when there is one, else
    the 1280x960 calibration scaled (the aspect ratio must stay 4:3)."""
    shipped = CALIB_DIR / f"semvo_pal_{width}x{height}.yaml"
    if shipped.is_file():
        return load_calibration(shipped)
    if width < 32 or height < 24 or abs(width * 3 - height * 4) > 4:
        raise SemvoError(f"resolution {width}x{height}: semvo's PAL calibration needs a 4:3 size "
                         f"of at least 32x24 (e.g. 1280x960, 640x480, 320x240)")
    base = load_calibration(CALIB_DIR / BASE_CALIBRATION)
    s = width / base.width
    poly = [a * s ** (1 - k) for k, a in enumerate(base.poly)]
    centre = [(c + 0.5) * s - 0.5 for c in base.center]
    annulus = None if base.annulus is None else [r * s for r in base.annulus]
    return OCamCamera(width, height, poly, centre, base.affine, annulus=annulus, mount=base.mount,
                      source=f"{BASE_CALIBRATION} scaled to {width}x{height}")


MIN_SIDE_PX, MAX_SIDE_PX = 16, 8192
"""The image sizes `semvo simulate` renders (a 40000x30000 frame would need tens of GB)."""


def parse_resolution(text: str) -> tuple[int, int]:
    """'WxH' -> (W, H); raises SemvoError."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise SemvoError(f"resolution '{text}' must look like WIDTHxHEIGHT, e.g. 1280x960") from None
    if not (MIN_SIDE_PX <= width <= MAX_SIDE_PX and MIN_SIDE_PX <= height <= MAX_SIDE_PX):
        raise SemvoError(f"resolution '{text}': width and height must be from {MIN_SIDE_PX} to "
                         f"{MAX_SIDE_PX} px")
    return width, height


def pinhole_view_pose(motion: CameraMotion, t: float, number: int) -> np.ndarray:
    """T_world_cam [4, 4] of pinhole view `number` at time `t` (s): on the body, turned by
    `number` golden angles from forward (views spread over every direction), 8 deg down."""
    return forward_view_pose(motion.T_world_body(t), number * GOLDEN_ANGLE, np.radians(8.0))


def pinhole_view_camera() -> PinholeCamera:
    """The perspective camera of --pinhole-views: 512 x 256, 90 deg horizontal field of view."""
    width, height = PINHOLE_SIZE
    f = (width / 2) / np.tan(np.radians(PINHOLE_HFOV_DEG) / 2)
    return PinholeCamera(width, height, f, f, (width - 1) / 2, (height - 1) / 2)


@dataclass
class Simulation:
    """Everything one (scenario, seed) run needs: world, atlas, agents, camera motion."""

    scenario: Scenario
    seed: int

    def __post_init__(self):
        self.world = generate_world(self.scenario.world, self.seed)
        self.atlas = build_atlas(np.random.default_rng(np.random.SeedSequence([self.seed, 4])))
        self.motion = CameraMotion(self.world, self.scenario.motion, self.seed)
        self.agents = spawn_agents(self.world, self.scenario.agents, self.seed, self.motion)

    def timestamp(self, index: int) -> float:
        return index / self.scenario.rate_hz

    def renderer(self, camera: Camera) -> Renderer:
        return Renderer(self.world, camera, self.atlas, self.agents, self.scenario.lighting,
                        noise_std=self.scenario.noise_std, vignetting=self.scenario.vignetting)

    def render_frame(self, renderer: Renderer, index: int,
                     pose_at: Callable[[float], np.ndarray] | None = None) -> RenderOutput:
        """Frame `index` through `renderer`: the camera at `pose_at(t)` (T_world_cam [4, 4] at
        time t, s; default the run's PAL pose for the renderer's mount), blurred by its motion
        over the scenario's exposure time centred on the frame's timestamp."""
        t = self.timestamp(index)
        if pose_at is None:
            def pose_at(time_s: float) -> np.ndarray:
                return self.motion.T_world_cam(time_s, renderer.camera.mount)
        exposure = None
        if self.scenario.exposure_ms > 0:
            half = self.scenario.exposure_ms / 2000.0
            exposure = Exposure(pose_at(t - half), pose_at(t + half), 2 * half)
        return renderer.render(pose_at(t), t, self.scenario.gain(t), noise_seed=(self.seed, index),
                               exposure=exposure)


@dataclass(frozen=True)
class RunSettings:
    """What one `simulate_sequence` run renders and writes (picklable, sent to the workers)."""

    scenario: Scenario
    seed: int
    out_dir: Path
    resolution: tuple[int, int]
    depth: bool
    panoramas: bool
    image_format: str
    jpeg_quality: int
    view_slots: dict[int, tuple[int, ...]]
    """frame index -> the numbers of the pinhole views taken at that frame"""


class FrameJob:
    """Renders frames of a run and writes their files; one per process (it holds the world)."""

    def __init__(self, settings: RunSettings):
        self.settings = settings
        self.sim = Simulation(settings.scenario, settings.seed)
        self.camera = pal_camera(*settings.resolution)
        self.renderer = self.sim.renderer(self.camera)
        self.panorama = (Panorama.for_camera(self.camera, round(self.camera.width * 1.6))
                         if settings.panoramas else None)
        self.view_renderer = self.sim.renderer(pinhole_view_camera()) if settings.view_slots else None

    def __call__(self, index: int) -> tuple[float, np.ndarray]:
        """Render and write frame `index` (and its pinhole views); returns (t, T_world_cam)."""
        s, sim = self.settings, self.sim
        t = sim.timestamp(index)
        T_world_cam = sim.motion.T_world_cam(t, self.camera.mount)
        frame = sim.render_frame(self.renderer, index)
        write_frame_files(s.out_dir, index, frame.image, frame.labels, frame.moving,
                          frame.depth_m if s.depth else None, s.image_format, self.panorama, s.jpeg_quality)
        for number in s.view_slots.get(index, ()):
            def pose_at(time_s: float, number: int = number) -> np.ndarray:
                return pinhole_view_pose(sim.motion, time_s, number)

            view = sim.render_frame(self.view_renderer, index, pose_at)
            folder = s.out_dir / "pinhole_views"
            write_rgb(folder / "images" / f"{number:06d}.png", view.image)
            write_labels(folder / "labels" / f"{number:06d}.png", view.labels)
        return t, T_world_cam


_WORKER_JOB: FrameJob | None = None  # the job of a worker process (set once by its initializer)


def _init_worker(settings: RunSettings) -> None:
    """Worker process set-up: its own world (deterministic, so the same as every other's), and
    OpenCV single-threaded (the workers already use every CPU; more threads only contend)."""
    global _WORKER_JOB
    import cv2

    cv2.setNumThreads(1)
    _WORKER_JOB = FrameJob(settings)


def _run_in_worker(index: int) -> tuple[float, np.ndarray]:
    return _WORKER_JOB(index)


# Thread-pool sizes of the BLAS / OpenMP libraries numpy may load. Workers already use every CPU;
# a multi-threaded BLAS in each (numpy's OpenBLAS spins its threads after every product) cost
# ~30% of the CPU time of a 1280x960 frame and slowed the other workers.
SINGLE_THREAD_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def single_threaded_children() -> Iterator[None]:
    """Processes started inside this context get one BLAS / OpenMP thread each (read when a
    library loads, so it must be in the environment the process starts with); the parent's
    environment is restored on exit. Values the user set are kept."""
    added = [name for name in SINGLE_THREAD_ENV if name not in os.environ]
    for name in added:
        os.environ[name] = "1"
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


def default_workers() -> int:
    """Rendering processes: one per CPU, at most 4."""
    return max(1, min(4, os.cpu_count() or 1))


def simulate_sequence(scenario: Scenario, out_dir: Path, frames: int, seed: int, resolution: tuple[int, int],
                      panoramas: bool = False, pinhole_views: int = 0, depth: bool = True,
                      image_format: str = "jpg", progress: Callable | None = None,
                      workers: int | None = None, jpeg_quality: int = JPEG_QUALITY) -> int:
    """Render `frames` frames of (scenario, seed) into the sequence folder `out_dir` (absent or
    empty), with `workers` processes (default: one per CPU; 1 renders in this process).
    `progress(iterable, total)` wraps the loop over finished frames (e.g. tqdm). Frames are
    recorded in order as they finish; an interrupted run keeps a valid prefix. Returns the
    number of frames written. Output does not depend on `workers`."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise SemvoError(f"{out_dir}: is a file, not a folder (choose a new output folder)")
    if out_dir.exists() and any(out_dir.iterdir()):
        raise SemvoError(f"{out_dir}: output folder exists and is not empty (choose a new one)")
    if frames < 1:
        raise SemvoError(f"--frames must be at least 1, got {frames}")
    if seed < 0:  # numpy's generators take no negative seed
        raise SemvoError(f"--seed must be >= 0, got {seed}")
    if pinhole_views < 0:
        raise SemvoError(f"--pinhole-views must be >= 0, got {pinhole_views}")
    if image_format not in ("jpg", "png"):
        raise SemvoError(f"image format must be jpg or png, got {image_format!r}")
    if not 1 <= jpeg_quality <= 100:
        raise SemvoError(f"--jpeg-quality must be 1..100, got {jpeg_quality}")
    camera = pal_camera(*resolution)
    view_frames = np.linspace(0, frames - 1, pinhole_views).round().astype(int) if pinhole_views else []
    view_slots: dict[int, tuple[int, ...]] = {}
    for number, index in enumerate(view_frames):
        view_slots[int(index)] = view_slots.get(int(index), ()) + (number,)
    if pinhole_views:
        for folder in ("images", "labels"):
            (out_dir / "pinhole_views" / folder).mkdir(parents=True, exist_ok=True)
    settings = RunSettings(scenario, seed, out_dir, resolution, depth, panoramas, image_format, jpeg_quality,
                           view_slots)
    workers = min(default_workers() if workers is None else max(1, workers), frames)
    description = f"{scenario.description} (semvo simulate, scenario {scenario.name}, seed {seed})"
    with SequenceWriter(out_dir, camera, f"{scenario.name}-{seed}", description, scenario.rate_hz,
                        depth, panoramas) as writer:
        if workers == 1:
            job = FrameJob(settings)
            results = (job(index) for index in range(frames))
            _record(writer, results, frames, progress)
        else:
            context = multiprocessing.get_context("spawn")  # no fork: Embree's threads do not survive it
            with single_threaded_children(), ProcessPoolExecutor(workers, mp_context=context,
                                                                  initializer=_init_worker,
                                                                  initargs=(settings,)) as pool:
                try:
                    _record(writer, pool.map(_run_in_worker, range(frames)), frames, progress)
                finally:
                    pool.shutdown(wait=True, cancel_futures=True)
    return writer.frames_written


def _record(writer: SequenceWriter, results, total: int, progress: Callable | None) -> None:
    for t, T_world_cam in (results if progress is None else progress(results, total)):
        writer.append(t, T_world_cam)
