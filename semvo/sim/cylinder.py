"""Real texture with exact ground truth: a real panorama on a large cylinder, seen through a real PAL.

The panorama wraps a vertical cylinder of radius `radius_m` around the world origin (z up):
column j at azimuth 2*pi*j/W (clockwise seen from above, as semvo's panorama convention),
row i at height radius_m * tan(elevation_i) with the elevation linear from `elevation_top_deg`
(row 0) to `elevation_bottom_deg` (last row); beyond those rows the edge rows continue. A camera
moving inside sees the real image texture with exact parallax, so odometry can be measured on
real texture with exact ground truth (issue: real-texture benchmark). Nothing is committed: the
benchmark renders it into a temporary folder.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from eval.trajectory_io import format_tum_line
from semvo.camera import Camera, load_calibration, save_calibration
from semvo.io.images import read_image, write_depth, write_image
from semvo.io.output import make_folder


@dataclass
class CylinderWorld:
    """A panorama (RGB uint8 [h, w, 3]) on a cylinder; see the module docstring."""

    panorama: np.ndarray
    radius_m: float = 20.0
    elevation_top_deg: float = 50.0
    elevation_bottom_deg: float = -30.0

    def trace(self, origins_world: np.ndarray, directions_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Colours [N, 3] uint8 and ranges [N] m along unit rays from origins inside the cylinder."""
        ox, oy = origins_world[:, 0], origins_world[:, 1]
        dx, dy = directions_world[:, 0], directions_world[:, 1]
        a = dx * dx + dy * dy
        b = 2 * (ox * dx + oy * dy)
        c = ox * ox + oy * oy - self.radius_m**2
        with np.errstate(invalid="ignore", divide="ignore"):
            ranges = (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)
        hits = origins_world + ranges[:, None] * directions_world
        height, width = self.panorama.shape[:2]
        azimuth = np.arctan2(hits[:, 1], hits[:, 0])
        columns = (-azimuth % (2 * np.pi)) / (2 * np.pi) * width
        elevation = np.degrees(np.arctan2(hits[:, 2], self.radius_m))
        top, bottom = self.elevation_top_deg, self.elevation_bottom_deg
        rows = np.clip((top - elevation) / (top - bottom) * height - 0.5, 0, height - 1)
        return sample_bilinear(self.panorama, columns, rows), ranges


def sample_bilinear(
    image: np.ndarray, columns: np.ndarray, rows: np.ndarray, block: int = 1024
) -> np.ndarray:
    """Bilinear samples [N, C] of `image` at float (column, row) [N]; columns wrap around."""
    count = len(columns)
    padded = -(-count // block) * block
    maps = np.zeros((2, padded), np.float32)
    maps[0, :count], maps[1, :count] = columns, rows
    # cv2.remap takes maps of at most 32767 x 32767: fold the N samples into rows of `block`.
    samples = cv2.remap(
        image,
        maps[0].reshape(-1, block),
        maps[1].reshape(-1, block),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_WRAP,
    )
    return samples.reshape(padded, -1)[:count]


def smooth_path_T_world_cam(
    times_s: np.ndarray,
    amplitude_m: float = 5.0,
    period_s: float = 60.0,
    height_m: float = 0.0,
    seed: int = 0,
) -> np.ndarray:
    """[N, 4, 4] T_world_cam of an axis-up camera on a Lissajous path inside the cylinder.

    The camera's optical axis points up (world +z); it yaws with the direction of travel and
    vibrates slightly in roll and pitch, as a robot does.
    """
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi, 4)
    w = 2 * np.pi / period_s
    x = amplitude_m * np.sin(w * times_s + phase[0])
    y = 0.6 * amplitude_m * np.sin(2 * w * times_s + phase[1])
    vx = amplitude_m * w * np.cos(w * times_s + phase[0])
    vy = 1.2 * amplitude_m * w * np.cos(2 * w * times_s + phase[1])
    yaw = np.unwrap(np.arctan2(vy, vx))
    roll = np.radians(0.5) * np.sin(7.3 * times_s + phase[2])
    pitch = np.radians(0.5) * np.sin(5.1 * times_s + phase[3])
    poses = np.tile(np.eye(4), (len(times_s), 1, 1))
    poses[:, :3, :3] = Rotation.from_euler("zyx", np.stack([yaw, pitch, roll], axis=1)).as_matrix()
    poses[:, :3, 3] = np.stack([x, y, np.full_like(x, height_m)], axis=1)
    return poses


def render_frame(
    world: CylinderWorld,
    camera: Camera,
    T_world_cam: np.ndarray,
    rng: np.random.Generator,
    noise_sigma: float = 2.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Render one RGB image [H, W, 3] uint8 and its range map [H, W] float32 m (NaN outside)."""
    valid = camera.valid_mask()
    bearings_cam = camera.bearing_grid()[valid]
    directions_world = bearings_cam @ T_world_cam[:3, :3].T
    origins = np.broadcast_to(T_world_cam[:3, 3], directions_world.shape)
    colours, ranges = world.trace(origins, directions_world)
    image = np.zeros((camera.height, camera.width, 3), np.uint8)
    noisy = colours.astype(np.float32) + rng.normal(0, noise_sigma, colours.shape).astype(np.float32)
    image[valid] = np.clip(noisy, 0, 255).astype(np.uint8)
    depth = np.full((camera.height, camera.width), np.nan, np.float32)
    depth[valid] = ranges
    return image, depth


def write_cylinder_sequence(
    panorama_path: str | Path,
    calib_path: str | Path,
    out_dir: str | Path,
    frames: int = 300,
    rate_hz: float = 10.0,
    seed: int = 0,
    radius_m: float = 20.0,
) -> Path:
    """Render a sequence folder (images/, depth/, times.txt, groundtruth.txt, calib.yaml)."""
    out_dir = Path(out_dir)
    camera = load_calibration(calib_path)
    world = CylinderWorld(read_image(panorama_path), radius_m=radius_m)
    make_folder(out_dir / "images")
    make_folder(out_dir / "depth")
    save_calibration(camera, out_dir / "calib.yaml")
    (out_dir / "meta.yaml").write_text(
        f"name: cylinder-{Path(panorama_path).stem}\nrate_hz: {rate_hz:g}\n"
        f"description: {Path(panorama_path).name} on a {radius_m:g} m "
        f"cylinder through {Path(calib_path).name}\n"
    )
    times = np.arange(frames) / rate_hz
    poses = smooth_path_T_world_cam(times, seed=seed)
    rng = np.random.default_rng(seed)
    with open(out_dir / "times.txt", "w") as times_file, open(out_dir / "groundtruth.txt", "w") as gt_file:
        for index, (t, T_world_cam) in enumerate(zip(times, poses, strict=True)):
            image, depth = render_frame(world, camera, T_world_cam, rng)
            write_image(out_dir / "images" / f"{index:06d}.png", image)
            write_depth(out_dir / "depth" / f"{index:06d}.png", depth)
            times_file.write(f"{float(t)!r}\n")
            gt_file.write(format_tum_line(t, T_world_cam) + "\n")
    return out_dir
