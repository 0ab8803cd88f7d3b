"""Camera trajectories along the world's sidewalks or roads: T_world_cam(t), a pure, smooth
function of time with deterministic vibration.

Body frame: x forward, y left, z up. For an axis-up PAL the camera frame equals the body frame
(camera z = world up when level); a down mount turns it about x by 180 deg; a forward-looking
perspective camera (pinhole views) has z forward, x right, y down.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semvo.camera import Mount
from semvo.sim.labels import SimClass as C
from semvo.sim.paths import LoopPath
from semvo.sim.world import World

GROUND_CLASSES = (C.ROAD, C.SIDEWALK, C.CROSSWALK, C.CURB, C.LANE_MARKING, C.TERRAIN)

R_BODY_CAM_UP = np.eye(3)
R_BODY_CAM_DOWN = np.diag([1.0, -1.0, -1.0])
R_BODY_FORWARD_CAM = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class MotionProfile:
    """How the camera moves."""

    on_road: bool = False
    """drive in the road's lane (vehicle) instead of walking the sidewalk (robot)"""
    height_m: float = 0.65
    """camera height above the surface it moves on"""
    speed_mps: float = 1.0
    """speed along the path"""
    corner_radius_m: float = 1.5
    """turn radius at street corners"""
    vibration_deg: float = 0.6
    """amplitude of roll/pitch vibration"""
    vibration_hz: float = 2.0
    """typical vibration frequency"""
    bob_m: float = 0.005
    """amplitude of vertical bobbing"""
    yaw_sweep_deg: float = 0.0
    """amplitude of a slow yaw sweep on top of the path heading (rapid motion)"""
    yaw_sweep_hz: float = 0.0
    """frequency of the yaw sweep"""
    shake_deg: float = 0.0
    """amplitude of fast shaking about all axes"""
    shake_hz: float = 6.0
    """typical shaking frequency"""


def yaw_pitch_roll_matrix(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) for [N] angles (rad): [N, 3, 3]."""
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    R = np.empty(np.shape(yaw) + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


class CameraMotion:
    """The camera's path through `world` for `profile`, deterministic from `seed`.

    The path circles a 2 x 2 group of interior blocks (fewer where the world is smaller):
    on the sidewalk 2.15 m from the curb (robot), or in the road's right lane (vehicle).
    """

    def __init__(self, world: World, profile: MotionProfile, seed: int):
        self.profile = profile
        rng = np.random.default_rng(np.random.SeedSequence([seed, 3]))
        p = world.params
        i0, j0 = min(1, p.blocks_x - 1), min(1, p.blocks_y - 1)
        i1, j1 = min(i0 + 1, p.blocks_x - 1), min(j0 + 1, p.blocks_y - 1)
        x0, y0, x1, y1 = world.group_slab(i0, j0, i1, j1)
        if profile.on_road:
            inset, self.surface_height_m = -(p.road_width_m / 2 - 2.0), 0.0
        else:
            inset, self.surface_height_m = 2.15, 0.12
        clockwise = True if profile.on_road else bool(rng.random() < 0.5)  # vehicles keep right
        self.path = LoopPath(x0 + inset, y0 + inset, x1 - inset, y1 - inset, profile.corner_radius_m,
                             clockwise)
        self.s0_m = float(rng.uniform(0, self.path.length))
        # vibration: sums of sinusoids with seeded frequencies and phases, [3 axes, K terms]
        k = 3
        self._vib_freq = profile.vibration_hz * rng.uniform(0.6, 1.6, (3, k))
        self._vib_phase = rng.uniform(0, 2 * np.pi, (4, k))
        self._shake_freq = profile.shake_hz * rng.uniform(0.7, 1.4, (3, k))
        self._shake_phase = rng.uniform(0, 2 * np.pi, (3, k))
        self._sweep_phase = float(rng.uniform(0, 2 * np.pi))

    @staticmethod
    def _wave(t: np.ndarray, freq: np.ndarray, phase: np.ndarray) -> np.ndarray:
        """[N] sum of unit sinusoids normalised to about unit amplitude."""
        waves = np.sin(2 * np.pi * freq[None, :] * t[:, None] + phase[None, :])
        return waves.sum(axis=1) / np.sqrt(len(freq))

    def T_world_body(self, t) -> np.ndarray:
        """[N, 4, 4] body poses at times t [N] (s); a scalar t gives [4, 4]."""
        scalar = np.ndim(t) == 0
        t = np.atleast_1d(np.asarray(t, np.float64))
        pr = self.profile
        xy, heading = self.path.evaluate(self.s0_m + pr.speed_mps * t)
        vib, shake = np.radians(pr.vibration_deg), np.radians(pr.shake_deg)
        roll = vib * self._wave(t, self._vib_freq[0], self._vib_phase[0])
        pitch = vib * self._wave(t, self._vib_freq[1], self._vib_phase[1])
        yaw = heading + 0.3 * vib * self._wave(t, self._vib_freq[2], self._vib_phase[2])
        if pr.yaw_sweep_deg:
            sweep = np.sin(2 * np.pi * pr.yaw_sweep_hz * t + self._sweep_phase)
            yaw = yaw + np.radians(pr.yaw_sweep_deg) * sweep
        if pr.shake_deg:
            roll = roll + shake * self._wave(t, self._shake_freq[0], self._shake_phase[0])
            pitch = pitch + shake * self._wave(t, self._shake_freq[1], self._shake_phase[1])
            yaw = yaw + shake * self._wave(t, self._shake_freq[2], self._shake_phase[2])
        bob = pr.bob_m * self._wave(t, self._vib_freq[0] * 1.3, self._vib_phase[3])
        z = self.surface_height_m + pr.height_m + bob
        T = np.tile(np.eye(4), (len(t), 1, 1))
        T[:, :3, :3] = yaw_pitch_roll_matrix(yaw, pitch, roll)
        T[:, :2, 3] = xy
        T[:, 2, 3] = z
        return T[0] if scalar else T

    def T_world_cam(self, t, mount: Mount | str = Mount.UP) -> np.ndarray:
        """Camera poses at times t for a PAL mounted `up` (default) or `down`."""
        R = R_BODY_CAM_UP if Mount(mount) is Mount.UP else R_BODY_CAM_DOWN
        T_body_cam = np.eye(4)
        T_body_cam[:3, :3] = R
        return self.T_world_body(t) @ T_body_cam

    def path_length_m(self, duration_s: float) -> float:
        return self.profile.speed_mps * duration_s


def forward_view_pose(T_world_body: np.ndarray, yaw_rad: float, pitch_rad: float = 0.0) -> np.ndarray:
    """T_world_cam of a perspective camera on the body looking at `yaw_rad` from forward (left
    positive), tilted down by `pitch_rad`."""
    T_body_cam = np.eye(4)
    R_body_view = yaw_pitch_roll_matrix(np.array(yaw_rad), np.array(pitch_rad), np.array(0.0))
    T_body_cam[:3, :3] = R_body_view @ R_BODY_FORWARD_CAM
    return T_world_body @ T_body_cam


def path_obstructions(world: World, positions_world: np.ndarray, clearance_m: float = 0.3) -> np.ndarray:
    """Indices of the camera positions [N, 3] (world frame, m) that static geometry other than
    the ground blocks: a triangle of a wall, building, pole, tree, parked car... whose bounding
    box, grown by `clearance_m` horizontally, holds the position, and whose height range overlaps
    0.2 m above the ground to 0.3 m above the camera. A camera path must never have any (it would
    pass through the object, e.g. a wall across the sidewalk)."""
    standing = ~np.isin(world.mesh.class_ids, GROUND_CLASSES)
    triangles = world.mesh.triangles[standing]
    low, high = triangles.min(axis=1), triangles.max(axis=1)
    blocked = []
    for start in range(0, len(positions_world), 64):
        chunk = np.asarray(positions_world[start : start + 64], np.float64)
        xy, z = chunk[:, None, :2], chunk[:, None, 2]
        near = (low[None, :, :2] - clearance_m <= xy) & (xy <= high[None, :, :2] + clearance_m)
        inside = np.all(near, axis=2)
        inside &= (low[None, :, 2] < z + 0.3) & (high[None, :, 2] > 0.2)
        blocked.extend(start + np.flatnonzero(inside.any(axis=1)))
    return np.asarray(blocked, np.int64)
