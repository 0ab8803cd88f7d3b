"""Render speed of `semvo simulate`: frames per second written to disk (image, labels, depth,
encoding included), after the one-off world / texture / scene set-up, which is reported apart.

Two figures per case: `frames/s` is the wall-clock rate of `simulate_sequence` with its default
worker processes (one per CPU), as the machine is loaded right now (the load average is printed:
other programs running at the same time slow it down); `CPU ms` is the CPU time one frame costs
(render + encode + write, measured in this process), and `ideal/s` = CPUs / CPU time, the rate
on an otherwise idle machine.

    python eval/benchmarks/sim_speed.py [--frames 40]

Target: >= 5 frames/s at 1280x960 with labels and depth on a 2-core machine.
"""

from __future__ import annotations

import os

# this process's CPU-time figure stands for a worker's: one BLAS thread, as the workers have
# (semvo.sim.simulate starts them so); set before numpy loads
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from semvo.sim.scenarios import get_scenario  # noqa: E402
from semvo.sim.simulate import FrameJob, RunSettings, simulate_sequence  # noqa: E402
from semvo.sim.writer import JPEG_QUALITY  # noqa: E402

CASES = (("campus-static", (1280, 960)), ("campus-dynamic", (1280, 960)), ("street-vehicle", (1280, 960)),
         ("campus-crowd", (1280, 960)), ("campus-static", (640, 480)), ("campus-dynamic", (640, 480)))


def measure(name: str, resolution: tuple[int, int], frames: int, image_format: str) -> tuple[float, float]:
    """(seconds to the first frame, frames per second after it) of one run written to a
    temporary folder."""
    stamps: list[float] = []

    def progress(results, total):
        for result in results:
            stamps.append(time.perf_counter())
            yield result

    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        simulate_sequence(get_scenario(name), Path(tmp) / "run", frames, 1, resolution,
                          image_format=image_format, progress=progress)
        end = time.perf_counter()
    return stamps[0] - start, (frames - 1) / (end - stamps[0])


def cpu_per_frame(name: str, resolution: tuple[int, int], frames: int, image_format: str) -> float:
    """CPU seconds of rendering and writing one frame, in this process (after set-up)."""
    with tempfile.TemporaryDirectory() as tmp:
        settings = RunSettings(get_scenario(name), 1, Path(tmp), resolution, True, False, image_format,
                               JPEG_QUALITY, {})
        for folder in ("images", "semantics", "motion", "depth"):
            (Path(tmp) / folder).mkdir()
        job = FrameJob(settings)
        job(0)
        start = time.process_time()
        for index in range(1, frames):
            job(index)
        return (time.process_time() - start) / (frames - 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--png", action="store_true", help="PNG images instead of JPEG q95")
    args = parser.parse_args()
    image_format = "png" if args.png else "jpg"
    load = os.getloadavg()[0]
    print(f"{os.cpu_count()} CPUs, load average {load:.2f} before the run; {args.frames} frames per case, "
          f"images {image_format}, labels + depth PNG")
    cpus = os.cpu_count() or 1
    print(f"{'scenario':<16}{'resolution':>12}{'set-up s':>10}{'frames/s':>10}{'CPU ms':>9}{'ideal/s':>9}")
    for name, resolution in CASES:
        setup, fps = measure(name, resolution, args.frames, image_format)
        cpu = cpu_per_frame(name, resolution, max(6, args.frames // 4), image_format)
        print(f"{name:<16}{resolution[0]:>7}x{resolution[1]:<4}{setup:>10.1f}{fps:>10.2f}"
              f"{cpu * 1000:>9.0f}{cpus / cpu:>9.2f}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
