"""How close do `semvo simulate` frames look to real images, in the statistics a feature tracker
and a semantic gate care about? Three tables:

    python eval/benchmarks/sim_realism.py [--real-dir ../shared/data/pass_panoramas] [--frames 4]
    python eval/benchmarks/sim_realism.py --classes [--camvid-dir ../shared/data/camvid] [--seeds 301 ...]
    python eval/benchmarks/sim_realism.py --moving [--seeds 301 ...] [--frames 30]

Default: corner density and Sobel gradient magnitudes of whole frames, simulated (unfolded with
semvo.camera.Panorama) vs the real unfolded PASS panoramas, at the same size. Target: every
figure within a factor of 2 of the real one.

--classes: FAST corners (threshold 20, non-maximum suppression) per 10k pixels inside each class
(class masks eroded by 2 px), on the simulator's pinhole views (512x256, 90 deg, as
`semvo simulate --pinhole-views` writes them) of campus-dynamic and street-vehicle vs the CamVid
frames (480x360, train + val), pooled over all frames; and the rectangularity (area / bounding
box area) of person blobs, median over the blobs of at least 100 px that do not touch the image
border. Target: every class ratio within 0.5-2x, person rectangularity <= 0.7.

--moving: the share of the valid annular pixels (640x480 PAL) that see a moving agent, per frame
(mean and 10th percentile over the frames), and how much of the pixels whose label differs from
the static twin's (`--agent-density 0`) the motion mask covers.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from semvo.camera import Panorama
from semvo.sim.labels import SimClass as C
from semvo.sim.scenarios import SCENARIOS, get_scenario, with_agent_density
from semvo.sim.simulate import Simulation, pal_camera, pinhole_view_camera, pinhole_view_pose

SHARED = Path(__file__).resolve().parents[3] / "shared" / "data"
REAL_DIR = SHARED / "pass_panoramas"
CAMVID_DIR = SHARED / "camvid"
SIZE = (2048, 692)  # the real panoramas' size (width, height)
CORNER_SETTINGS = {"maxCorners": 200000, "qualityLevel": 0.01, "minDistance": 3, "blockSize": 3}
SCENARIO_SEEDS = (("campus-dynamic", 1), ("street-vehicle", 1), ("campus-static", 2))

FAST_THRESHOLD = 20
ERODE_PX = 2
MIN_BLOB_PX = 100
CLASS_SCENARIOS = ("campus-dynamic", "street-vehicle")
MEASURE_SEEDS = (301, 302, 303, 304, 305)  # never used while choosing the simulator's settings
# class -> (CamVid ids, simulator ids). CamVid's road holds its markings and its pavement the
# curbs; its building holds walls (SegNet's 11-class grouping of the 32 CamVid classes).
CLASS_GROUPS = {
    "road": ((3,), (C.ROAD, C.LANE_MARKING, C.CROSSWALK)),
    "sidewalk": ((4,), (C.SIDEWALK, C.CURB)),
    "building": ((1,), (C.BUILDING, C.WALL)),
    "vegetation": ((5,), (C.VEGETATION,)),
    "car": ((8,), (C.CAR,)),
    "person": ((9,), (C.PERSON,)),
}
CAMVID_PERSON, SIM_PERSON = 9, C.PERSON


def statistics(grey: np.ndarray, mask: np.ndarray) -> dict[str, float]:
    """Corners per megapixel of `mask` and Sobel magnitude median / 90th percentile inside it."""
    corners = cv2.goodFeaturesToTrack(grey, mask=mask.astype(np.uint8) * 255, **CORNER_SETTINGS)
    count = 0 if corners is None else len(corners)
    g = grey.astype(np.float32)
    magnitude = np.hypot(cv2.Sobel(g, cv2.CV_32F, 1, 0), cv2.Sobel(g, cv2.CV_32F, 0, 1))
    inner = cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    values = magnitude[inner]
    return {"corners_per_mpx": count / (mask.sum() / 1e6), "sobel_median": float(np.median(values)),
            "sobel_p90": float(np.percentile(values, 90))}


def real_statistics(real_dir: Path) -> list[dict[str, float]]:
    stats = []
    for path in sorted(real_dir.glob("*.png")):
        image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        image = cv2.resize(image, SIZE, interpolation=cv2.INTER_AREA) if image.shape[::-1] != SIZE else image
        stats.append(statistics(image, image > 8))
    return stats


def simulated_statistics(frames_per_run: int) -> list[dict[str, float]]:
    camera = pal_camera(1280, 960)
    panorama = Panorama.for_camera(camera, *SIZE)
    valid = panorama.unfold_labels(np.where(camera.valid_mask(), 0, 255).astype(np.uint8)) == 0
    stats = []
    for name, seed in SCENARIO_SEEDS:
        sim = Simulation(get_scenario(name), seed)
        renderer = sim.renderer(camera)
        for index in np.linspace(0, 400, frames_per_run).astype(int):
            frame = sim.render_frame(renderer, int(index))
            grey = cv2.cvtColor(panorama.unfold(frame.image), cv2.COLOR_RGB2GRAY)
            stats.append(statistics(grey, valid))
    return stats


def panorama_table(real_dir: Path, frames: int) -> None:
    real = real_statistics(real_dir)
    if not real:
        raise SystemExit(f"no real panoramas in {real_dir}")
    sim = simulated_statistics(frames)
    print(f"real: {len(real)} panoramas from {real_dir}; simulated: {len(sim)} frames of "
          f"{', '.join(f'{n}/{s}' for n, s in SCENARIO_SEEDS)} at 1280x960, unfolded to {SIZE[0]}x{SIZE[1]}")
    print(f"{'metric':<18}{'simulated':>12}{'real':>12}{'sim/real':>10}  within 2x")
    for key in ("corners_per_mpx", "sobel_median", "sobel_p90"):
        s, r = np.mean([x[key] for x in sim]), np.mean([x[key] for x in real])
        ratio = s / r
        print(f"{key:<18}{s:>12.1f}{r:>12.1f}{ratio:>10.2f}  {'yes' if 0.5 <= ratio <= 2 else 'NO'}")


class ClassCorners:
    """FAST corners and pixels per class, summed over images (`add`)."""

    def __init__(self):
        self.detector = cv2.FastFeatureDetector_create(FAST_THRESHOLD, True)
        self.corners = dict.fromkeys(CLASS_GROUPS, 0)
        self.pixels = dict.fromkeys(CLASS_GROUPS, 0)
        self.rectangularity: list[float] = []
        self.images = 0

    def add(self, grey: np.ndarray, labels: np.ndarray, side: int, person_id: int) -> None:
        """One grey image [H, W] uint8 with its labels [H, W]; `side` 0 = CamVid ids, 1 = the
        simulator's (CLASS_GROUPS)."""
        points = self.detector.detect(grey)
        xy = np.array([p.pt for p in points]).reshape(-1, 2).round().astype(int)
        kernel = np.ones((2 * ERODE_PX + 1, 2 * ERODE_PX + 1), np.uint8)
        for name, ids in CLASS_GROUPS.items():
            mask = cv2.erode(np.isin(labels, ids[side]).astype(np.uint8), kernel) > 0
            self.pixels[name] += int(mask.sum())
            self.corners[name] += int(mask[xy[:, 1], xy[:, 0]].sum())
        self.rectangularity += blob_rectangularity(labels == person_id)
        self.images += 1

    def density(self, name: str) -> float:
        """Corners per 10k pixels of class `name` (NaN when it was never seen)."""
        return 1e4 * self.corners[name] / self.pixels[name] if self.pixels[name] else float("nan")


def blob_rectangularity(mask: np.ndarray) -> list[float]:
    """Area / bounding-box area of each 8-connected blob of `mask` [H, W] bool with at least
    MIN_BLOB_PX pixels that does not touch the image border."""
    count, _, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    height, width = mask.shape
    values = []
    for x, y, w, h, area in stats[1:count]:
        if area >= MIN_BLOB_PX and x > 0 and y > 0 and x + w < width and y + h < height:
            values.append(area / (w * h))
    return values


def camvid_corners(camvid_dir: Path) -> ClassCorners:
    counts = ClassCorners()
    for split in ("train", "val"):
        for path in sorted((camvid_dir / split).glob("*.jpg")):
            grey = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            labels = cv2.imread(str(camvid_dir / f"{split}annot" / f"{path.stem}.png"), cv2.IMREAD_UNCHANGED)
            counts.add(grey, labels, 0, CAMVID_PERSON)
    return counts


def simulated_corners(scenarios, seeds, views: int) -> ClassCorners:
    """Pinhole views as `semvo simulate --pinhole-views VIEWS` renders them over each scenario's
    default frames, one run per (scenario, seed)."""
    counts = ClassCorners()
    camera = pinhole_view_camera()
    for name in scenarios:
        scenario = get_scenario(name)
        for seed in seeds:
            sim = Simulation(scenario, seed)
            renderer = sim.renderer(camera)
            for number, index in enumerate(np.linspace(0, scenario.frames - 1, views).round().astype(int)):
                def pose_at(t, motion=sim.motion, number=number):
                    return pinhole_view_pose(motion, t, number)

                view = sim.render_frame(renderer, int(index), pose_at)
                counts.add(cv2.cvtColor(view.image, cv2.COLOR_RGB2GRAY), view.labels, 1, SIM_PERSON)
    return counts


def class_table(camvid_dir: Path, seeds, views: int, scenarios=CLASS_SCENARIOS) -> None:
    real = camvid_corners(camvid_dir)
    if not real.images:
        raise SystemExit(f"no CamVid frames in {camvid_dir}")
    sim = simulated_corners(scenarios, seeds, views)
    print(f"FAST (threshold {FAST_THRESHOLD}) corners per 10k pixels inside each class (masks eroded by "
          f"{ERODE_PX} px): {real.images} CamVid frames vs {sim.images} simulated pinhole views "
          f"({', '.join(scenarios)}; seeds {', '.join(map(str, seeds))}; {views} views a run)")
    print("| class | real CamVid | simulated | sim / real | within 0.5-2x |\n|---|---|---|---|---|")
    for name in CLASS_GROUPS:
        r, s = real.density(name), sim.density(name)
        ratio = s / r
        print(f"| {name} | {r:.1f} | {s:.1f} | {ratio:.2f} | {'yes' if 0.5 <= ratio <= 2 else 'NO'} |")
    print(f"person rectangularity (area / bounding box, median over blobs >= {MIN_BLOB_PX} px off the "
          f"border): CamVid {np.median(real.rectangularity):.2f} ({len(real.rectangularity)} blobs), "
          f"simulated {np.median(sim.rectangularity):.2f} ({len(sim.rectangularity)} blobs)")


def moving_shares(name: str, seed: int, frames: int) -> dict[str, float]:
    """Moving share per frame (mean, 10th percentile) of `frames` frames spread over the
    scenario's run at 640x480, and the motion mask's coverage of the pixels whose label differs
    from the static twin's."""
    scenario = get_scenario(name)
    camera = pal_camera(640, 480)
    valid = camera.valid_mask()
    sim = Simulation(replace(scenario, noise_std=0.0), seed)
    twin = Simulation(replace(with_agent_density(scenario, 0), noise_std=0.0), seed)
    renderer, twin_renderer = sim.renderer(camera), twin.renderer(camera)
    shares, differs, covered = [], 0, 0
    for index in np.linspace(0, scenario.frames - 1, frames).round().astype(int):
        frame = sim.render_frame(renderer, int(index))
        static = twin.render_frame(twin_renderer, int(index))
        shares.append(frame.moving[valid].mean())
        changed = (frame.labels != static.labels) & valid
        differs += int(changed.sum())
        covered += int((changed & frame.moving).sum())
    return {"mean": float(np.mean(shares)), "p10": float(np.percentile(shares, 10)),
            "coverage": covered / differs if differs else float("nan")}


def moving_table(seeds, frames: int) -> None:
    print(f"moving share of the valid annular pixels (640x480), {frames} frames a run spread over "
          f"its default length; seeds {', '.join(map(str, seeds))}")
    print("| scenario | mean | 10th percentile of frames | motion mask covers label changes |")
    print("|---|---|---|---|")
    for scenario in SCENARIOS:
        runs = [moving_shares(scenario.name, seed, frames) for seed in seeds]
        mean = np.mean([r["mean"] for r in runs])
        p10 = np.mean([r["p10"] for r in runs])
        coverages = [r["coverage"] for r in runs if np.isfinite(r["coverage"])]
        coverage = f"{100 * np.mean(coverages):.1f}%" if coverages else "no label changes"
        print(f"| {scenario.name} | {100 * mean:.1f}% | {100 * p10:.1f}% | {coverage} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--classes", action="store_true", help="per-class FAST density vs CamVid")
    parser.add_argument("--moving", action="store_true", help="moving shares of every scenario")
    parser.add_argument("--real-dir", type=Path, default=REAL_DIR)
    parser.add_argument("--camvid-dir", type=Path, default=CAMVID_DIR)
    parser.add_argument("--seeds", type=int, nargs="+", default=list(MEASURE_SEEDS))
    parser.add_argument("--views", type=int, default=20, help="pinhole views per run (--classes)")
    parser.add_argument("--frames", type=int, default=None,
                        help="frames per simulated run (default 4; --moving 30)")
    args = parser.parse_args()
    if args.classes:
        class_table(args.camvid_dir, args.seeds, args.views)
    elif args.moving:
        moving_table(args.seeds, args.frames or 30)
    else:
        panorama_table(args.real_dir, args.frames or 4)


if __name__ == "__main__":
    main()
