"""Ray-cast rendering through any semvo Camera with Embree (embreex).

Every valid pixel's bearing (camera.bearing_grid()) is rotated into the world and cast from the
camera centre into the static scene (one Embree scene built once) and into a small scene of the
moving agents near the camera (rebuilt per frame); the nearer hit wins. Colour = texture (mip-
mapped, chosen by the pixel footprint) * tint * (ambient + sun * max(0, n . l)), blended into
haze with distance; misses see a sky gradient. Then vignetting, exposure gain, sensor noise,
motion blur over the exposure time (the image flow of camera and agent motion, from the poses
at the shutter's opening and closing, on a coarse grid) and a mild optical blur.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from embreex import rtcore_scene as rtcs
from embreex.mesh_construction import TriangleMesh

from semvo.camera import Camera
from semvo.sim.agents import AgentSet
from semvo.sim.labels import UNKNOWN
from semvo.sim.labels import SimClass as C
from semvo.sim.meshes import Mesh
from semvo.sim.textures import MIP_LEVELS, TILE, TextureAtlas
from semvo.sim.world import World

AGENT_RADIUS_M = 70.0  # agents farther than this are not rendered (a person there is ~2 px wide)
MIN_INCIDENCE = 0.25  # |cos| floor of the footprint estimate at grazing angles
FLOW_GRID_PX = 8  # the exposure's image flow is computed every 8 px and interpolated between
MIN_BLUR_PX = 0.5  # flows shorter than this leave the image as it is
BLUR_TILE_PX = 128  # motion blur runs on the tiles where the image moves
MAX_BLUR_STEPS = 4  # at most 2^4 samples along the flow (flows up to 16 px are smeared evenly)


@dataclass(frozen=True)
class Exposure:
    """The shutter of one frame: the camera poses T_world_cam [4, 4] when it opens and closes,
    and the time it is open (s)."""

    T_world_cam_open: np.ndarray
    T_world_cam_close: np.ndarray
    duration_s: float


@dataclass(frozen=True)
class Lighting:
    """Sun, ambient light, sky and haze."""

    sun_azimuth_deg: float = 35.0
    """sun direction, degrees from east towards north"""
    sun_elevation_deg: float = 40.0
    """sun height above the horizon, degrees"""
    sun: float = 0.65
    """direct light strength"""
    ambient: float = 0.5
    """ambient light strength"""
    haze_m: float = 450.0
    """distance at which haze covers 63% of a surface"""
    sky_zenith: tuple[float, float, float] = (95.0, 140.0, 200.0)
    sky_horizon: tuple[float, float, float] = (200.0, 212.0, 225.0)

    def sun_direction(self) -> np.ndarray:
        az, el = np.radians(self.sun_azimuth_deg), np.radians(self.sun_elevation_deg)
        return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], np.float32)


@dataclass(frozen=True)
class RenderOutput:
    """One rendered frame, all [H, W] in the camera's image.

    image: uint8 [H, W, 3] RGB (black outside the valid area); labels: uint8 class ids (255
    outside the valid area); depth_m: float32 range along the ray, metres (NaN for sky and
    outside); moving: bool, pixels that see an agent moving at this time (standing people and
    parked cars are not).
    """

    image: np.ndarray
    labels: np.ndarray
    depth_m: np.ndarray
    moving: np.ndarray


# rows of the shading table, one column per triangle: stored quantity-major so that after the
# per-hit gather every quantity is one contiguous array (the hit-major layout streamed the whole
# gathered table from memory once per quantity read)
_U0, _V0, _U_E1, _V_E1, _U_E2, _V_E2 = range(6)
_NORMAL = slice(6, 9)
_COLOUR = slice(9, 12)
_TEXEL_M, _TEXTURE = 12, 13
_TABLE_ROWS = 14


def _shading_table(mesh: Mesh, atlas: TextureAtlas, lighting: Lighting,
                   out: np.ndarray | None = None) -> np.ndarray:
    """[14, N] float32, one column per triangle: texel coordinates (u, v) of vertex 0 and of the
    two edges, the normal, tint * light (RGB), level-0 texel size (m) and texture id; written
    into `out` [14, N] when given."""
    texel_m = atlas.texel_m[mesh.texture_ids]
    uv = mesh.uv_m / texel_m[:, None, None]
    light = lighting.ambient + lighting.sun * np.maximum(mesh.normals @ lighting.sun_direction(), 0.0)
    table = np.empty((_TABLE_ROWS, len(mesh)), np.float32) if out is None else out
    table[[_U0, _V0]] = uv[:, 0].T
    table[[_U_E1, _V_E1]] = (uv[:, 1] - uv[:, 0]).T
    table[[_U_E2, _V_E2]] = (uv[:, 2] - uv[:, 0]).T
    table[_NORMAL] = mesh.normals.T
    table[_COLOUR] = (mesh.tints * light[:, None]).T
    table[_TEXEL_M] = texel_m
    table[_TEXTURE] = mesh.texture_ids
    return table


def _packed_texels(atlas: TextureAtlas) -> np.ndarray:
    """[M] uint32, the atlas texels as RGBX words: one 4-byte gather per hit, not three bytes."""
    rgbx = np.zeros((len(atlas.texels), 4), np.uint8)
    rgbx[:, :3] = atlas.texels
    return rgbx.view(np.uint32).ravel()


def _scene(mesh: Mesh):
    scene = rtcs.EmbreeScene()
    TriangleMesh(scene, np.ascontiguousarray(mesh.triangles, np.float32))
    return scene


class Renderer:
    """Renders `world` (and `agents`) through `camera`.

    Args:
        world: the static world.
        camera: any semvo Camera; only its valid pixels are cast.
        atlas: the world's textures.
        agents: moving agents (default none).
        lighting: sun, sky and haze.
        noise_std: sensor noise standard deviation, grey levels (0 = none).
        blur_sigma: Gaussian blur of the final image, pixels (0 = none).
        vignetting: relative darkening at the image's outermost valid radius from the principal
            point, falling off with the 4th power of the radius (0 = none).
    """

    def __init__(self, world: World, camera: Camera, atlas: TextureAtlas, agents: AgentSet | None = None,
                 lighting: Lighting | None = None, noise_std: float = 0.0, blur_sigma: float = 0.4,
                 vignetting: float = 0.0):
        self.world, self.camera, self.atlas = world, camera, atlas
        self.agents = agents if agents is not None else AgentSet(())
        self.lighting = lighting if lighting is not None else Lighting()
        self.noise_std, self.blur_sigma = float(noise_std), float(blur_sigma)
        mask = camera.valid_mask()
        self._vignette = self._vignette_gain(camera, mask, vignetting)
        rows, cols = np.arange(FLOW_GRID_PX // 2, camera.height, FLOW_GRID_PX), np.arange(
            FLOW_GRID_PX // 2, camera.width, FLOW_GRID_PX)
        grid_pixels = (rows[:, None] * camera.width + cols[None, :]).ravel()
        ray_of_pixel = np.full(camera.height * camera.width, -1, np.int64)
        ray_of_pixel[np.flatnonzero(mask)] = np.arange(mask.sum())
        self._flow_grid_shape = (len(rows), len(cols))
        self._flow_grid_rays = ray_of_pixel[grid_pixels]  # -1: the grid point is not a valid pixel
        self._valid_rgb = np.repeat(mask[:, :, None], 3, axis=2).astype(np.uint8)
        self._pixel_index = np.flatnonzero(mask)
        self._valid_flat = mask.ravel()  # scatters by this bool mask beat scatters by the index
        grid = camera.bearing_grid()
        self._bearings_cam = np.ascontiguousarray(grid[mask], np.float32)
        self._pixel_angle = self._pixel_angles(grid, mask)
        self._static_scene = _scene(world.mesh)
        # the static triangles' shading columns and classes, followed by room for the agents'
        # (rewritten every frame): one table to gather from without a per-frame concatenation
        n_static, n_agents = len(world.mesh), self.agents.triangle_capacity
        self._table = np.empty((_TABLE_ROWS, n_static + n_agents), np.float32)
        _shading_table(world.mesh, atlas, self.lighting, out=self._table[:, :n_static])
        self._classes = np.empty(n_static + n_agents, np.uint8)
        self._classes[:n_static] = world.mesh.class_ids
        # per-hit gathers of the table land here (flat, viewed as [14, hits]): a fresh ~30 MB array
        # a frame costs page faults
        self._columns = np.empty(_TABLE_ROWS * len(self._pixel_index), np.float32)
        self._sky_zenith = np.asarray(self.lighting.sky_zenith, np.float32)
        self._sky_horizon = np.asarray(self.lighting.sky_horizon, np.float32)
        self._level_offsets = np.ascontiguousarray(atlas.level_offsets, np.int32).ravel()  # [T * MIP_LEVELS]
        self._texels_rgbx = _packed_texels(atlas)
        self._noise_bank: np.ndarray | None = None
        self._pixel_grid: np.ndarray | None = None  # [H, W, 2] (column, row), made at the first blur

    @staticmethod
    def _vignette_gain(camera: Camera, mask: np.ndarray, strength: float) -> np.ndarray | None:
        """[N] float32 gain of each valid pixel, 1 - strength * (r / r_max)^4 with r the distance
        from the principal point (the image of the optical axis); None without vignetting."""
        if strength <= 0 or not mask.any():
            return None
        rows, cols = np.nonzero(mask)
        pixels, _ = camera.project(np.array([[0.0, 0.0, 1.0]]))
        cx, cy = pixels[0]
        radius = np.hypot(cols - cx, rows - cy)
        return (1.0 - strength * (radius / radius.max()) ** 4).astype(np.float32)

    @staticmethod
    def _pixel_angles(grid: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """[N] angular size of each valid pixel, radians (from its neighbours' bearings)."""
        right = np.roll(grid, -1, axis=1)
        down = np.roll(grid, -1, axis=0)
        with np.errstate(invalid="ignore"):
            dx = np.linalg.norm(right - grid, axis=2)
            dy = np.linalg.norm(down - grid, axis=2)
        angle = np.fmax(dx, dy)
        fallback = np.nanmedian(angle[mask]) if mask.any() else 1e-3
        angle = np.where(np.isfinite(angle), angle, fallback)
        return angle[mask].astype(np.float32)

    def render(self, T_world_cam: np.ndarray, t: float = 0.0, gain: float = 1.0,
               noise_seed: tuple[int, ...] | None = None, exposure: Exposure | None = None) -> RenderOutput:
        """Render the camera at pose `T_world_cam` [4, 4] at time `t` (s, places the agents).

        gain: exposure multiplier; noise_seed: seeds the sensor noise (deterministic frames);
        exposure: the shutter, for motion blur (None = an instant, no blur).
        """
        T_world_cam = np.asarray(T_world_cam, np.float64)
        centre = T_world_cam[:3, 3]
        directions = self._bearings_cam @ T_world_cam[:3, :3].astype(np.float32).T
        # one origin for every ray: a broadcast view (embreex reads strided arrays), not a copy
        centre32 = centre.astype(np.float32)
        hit = self._static_scene.run(np.broadcast_to(centre32, directions.shape), directions, output=1)
        prim, tfar, u, v = hit["primID"], hit["tfar"], hit["u"], hit["v"]
        n_static = len(self.world.mesh)
        moving = np.zeros(len(prim), bool)
        agent_velocity = None  # [M, 3] world velocity of each agent triangle, m/s, when agents are cast
        agents = self.agents.mesh_at(t, centre[:2], AGENT_RADIUS_M)
        agent_mesh = agents.mesh
        rays = self._agent_rays(T_world_cam, *self.agents.bounding_spheres_at(t, centre[:2], AGENT_RADIUS_M))
        if len(agent_mesh) and len(rays):
            every = len(rays) == len(prim)  # (an agent close by): no gathers of all rays
            limit = np.minimum(tfar if every else np.take(tfar, rays), np.float32(AGENT_RADIUS_M + 10.0))
            agent_hit = _scene(agent_mesh).run(np.broadcast_to(centre32, (len(rays), 3)),
                                               directions if every else np.take(directions, rays, axis=0),
                                               dists=limit, output=1)
            hits = agent_hit["primID"] >= 0
            agent_rays = hits if every else rays[hits]  # a bool mask or indices of the rays
            agent_prim = agent_hit["primID"][hits]
            moving[agent_rays] = agents.moving[agent_prim]
            agent_velocity = agents.velocity_mps
            n_agent = len(agent_mesh)
            agent_columns = self._table[:, n_static:n_static + n_agent]
            _shading_table(agent_mesh, self.atlas, self.lighting, out=agent_columns)
            self._classes[n_static:n_static + n_agent] = agent_mesh.class_ids
            prim[agent_rays] = agent_prim + n_static
            tfar[agent_rays] = agent_hit["tfar"][hits]
            u[agent_rays] = agent_hit["u"][hits]
            v[agent_rays] = agent_hit["v"][hits]
        sky = prim < 0
        labels = np.full(len(prim), C.SKY, np.uint8)
        depth = np.full(len(prim), np.nan, np.float32)
        colour = np.empty((3, len(prim)), np.float32)  # channel-major: long inner loops
        if sky.mean() > 0.1:  # shade the hits only (the gathers cost less than shading the sky)
            # np.take: 2-4x quicker than fancy indexing (or bool masks) on these whole-frame arrays
            sky_rays, hits = np.flatnonzero(sky), np.flatnonzero(~sky)
            colour[:, sky_rays] = self._sky(np.take(directions, sky_rays, axis=0))
            p, range_m = np.take(prim, hits), np.take(tfar, hits)
            colour[:, hits] = self._shade(self._gather(p), np.take(u, hits), np.take(v, hits), range_m,
                                          np.take(directions, hits, axis=0), np.take(self._pixel_angle, hits))
            labels[hits] = np.take(self._classes, p)
            depth[hits] = range_m
        else:
            safe_prim = np.maximum(prim, 0)
            colour = self._shade(self._gather(safe_prim), u, v, np.where(sky, np.float32(1.0), tfar),
                                 directions, self._pixel_angle)
            if sky.any():
                colour[:, sky] = self._sky(directions[sky])
            labels = np.where(sky, labels, self._classes[safe_prim])
            depth = np.where(sky, depth, tfar)
        flow = (None if exposure is None
                else self._exposure_flow(exposure, directions, depth, prim, agent_velocity))
        return self._finish(colour, labels, depth, moving, gain, noise_seed, flow)

    def _exposure_flow(self, exposure: Exposure, directions: np.ndarray, depth: np.ndarray, prim: np.ndarray,
                       agent_velocity: np.ndarray | None) -> np.ndarray | None:
        """[H, W, 2] float32 image motion (x, y) in pixels from the shutter's opening to its closing,
        of the surfaces the rays see (directions [N, 3] world, depth [N] m, NaN = sky; prim [N]
        the triangle each ray sees, agents' after the static ones; agent_velocity [M, 3] m/s of
        the agent triangles, or None), computed on a FLOW_GRID_PX grid and interpolated; None
        when it is shorter than MIN_BLUR_PX everywhere."""
        rays = self._flow_grid_rays
        sampled = rays >= 0
        index = rays[sampled]
        range_m = depth[index]
        sky = ~np.isfinite(range_m)
        centre = exposure.T_world_cam_open[:3, 3] * 0.5 + exposure.T_world_cam_close[:3, 3] * 0.5
        # points in the world (sky: directions, at infinity); each pose sees them in its own frame
        points = centre + directions[index] * np.where(sky, 0.0, range_m)[:, None]
        shift = np.zeros_like(points)  # agents' own motion over half the exposure, m
        if agent_velocity is not None:
            agent_triangle = prim[index] - len(self.world.mesh)
            on_agent = agent_triangle >= 0
            velocity = agent_velocity[agent_triangle[on_agent]].astype(np.float64)
            shift[on_agent] = velocity * (exposure.duration_s / 2)
        pixels = []
        for T, sign in ((exposure.T_world_cam_open, -1.0), (exposure.T_world_cam_close, 1.0)):
            rotation = T[:3, :3]
            seen = np.where(sky[:, None], directions[index] @ rotation,
                            (points + sign * shift - T[:3, 3]) @ rotation)
            pixels.append(self.camera.project(seen)[0])
        motion = np.nan_to_num(pixels[1] - pixels[0]).astype(np.float32)
        if not np.any(np.abs(motion) >= MIN_BLUR_PX):
            return None
        coarse = np.zeros(self._flow_grid_shape + (2,), np.float32)
        coarse.reshape(-1, 2)[sampled] = motion
        return cv2.resize(coarse, (self.camera.width, self.camera.height), interpolation=cv2.INTER_LINEAR)

    def _agent_rays(self, T_world_cam: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """Indices of the rays that may hit one of the spheres (world centres [K, 3], radii [K]):
        those in the image bounding box of each sphere's outline (16 rays around its cone, with
        a margin), or all rays when an outline does not map to the image one to one."""
        if len(centres) == 0:
            return np.zeros(0, np.int64)
        camera = self.camera
        offsets_cam = (centres - T_world_cam[:3, 3]) @ T_world_cam[:3, :3]
        distance = np.linalg.norm(offsets_cam, axis=1)
        if np.any(distance <= radii * 1.05):
            return np.arange(len(self._pixel_index))
        axis = offsets_cam / distance[:, None]
        half_angle = np.arcsin(np.clip(radii * 1.05 / distance, 0.0, 1.0))
        helper = np.where(np.abs(axis[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
        e1 = np.cross(axis, helper)
        e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
        e2 = np.cross(axis, e1)
        phi = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        ring = (np.cos(half_angle)[:, None, None] * axis[:, None, :]
                + np.sin(half_angle)[:, None, None] * (np.cos(phi)[None, :, None] * e1[:, None, :]
                                                       + np.sin(phi)[None, :, None] * e2[:, None, :]))
        directions = np.concatenate([axis[:, None, :], ring], axis=1).reshape(-1, 3)
        pixels, _ = camera.project(directions)
        round_trip = camera.unproject(np.nan_to_num(pixels))
        faithful = np.all(np.isfinite(pixels), axis=1) & (np.sum(round_trip * directions, axis=1) > 0.999)
        # a cone around the optical axis (or its opposite) has no bounded image outline
        if not faithful.all() or np.any(np.abs(axis[:, 2]) >= np.cos(half_angle)):
            return np.arange(len(self._pixel_index))
        pixels = pixels.reshape(len(centres), 17, 2)
        low, high = pixels.min(axis=1), pixels.max(axis=1)
        margin = 0.15 * (high - low) + 3.0
        low = np.clip(np.floor(low - margin), 0, [camera.width, camera.height]).astype(int)
        high = np.clip(np.ceil(high + margin) + 1, 0, [camera.width, camera.height]).astype(int)
        mask = np.zeros((camera.height, camera.width), bool)
        for (x0, y0), (x1, y1) in zip(low, high, strict=True):
            mask[y0:y1, x0:x1] = True
        return np.flatnonzero(mask.ravel()[self._pixel_index])

    def _gather(self, prim: np.ndarray) -> np.ndarray:
        """[14, N] float32 C-contiguous shading-table columns of triangles `prim` [N] (static
        ids, then agent ids after them), in the renderer's scratch buffer (valid until the next
        call). Row-major on purpose: `table[:, prim]` would come out hit-major (column-major), and
        every quantity the shading reads would then be a strided array (a strided np.exp alone
        cost ~15 ms of a 1280x960 frame)."""
        columns = self._columns[:_TABLE_ROWS * len(prim)].reshape(_TABLE_ROWS, len(prim))
        # mode "clip": with "raise", np.take writes through a temporary copy (ids are in range)
        return np.take(self._table, prim, axis=1, out=columns, mode="clip")

    def _shade(self, columns: np.ndarray, u, v, range_m, directions, pixel_angle) -> np.ndarray:
        """[3, N] float32 colours (RGB 0..255) of hits with shading-table `columns` [14, N] at
        barycentrics u, v [N], range [N] m, world ray directions [N, 3], pixel sizes [N] rad.

        `columns` (the caller's per-hit gather) is used as scratch space and overwritten: this
        runs on ~0.5 M hits per 1280x960 frame, and fresh arrays of that size cost more to
        allocate (page faults) than the arithmetic on them."""
        # texel coordinates at level 0: vertex 0 + u * edge 1 + v * edge 2
        u_texel, v_texel = columns[_U0], columns[_V0]
        for edge_u, edge_v, weight in ((_U_E1, _V_E1, u), (_U_E2, _V_E2, v)):
            columns[edge_u] *= weight
            columns[edge_v] *= weight
            u_texel += columns[edge_u]
            v_texel += columns[edge_v]
        # pixel footprint on the surface, in level-0 texels: range * pixel angle / |cos| / texel size
        cos = columns[_NORMAL.start]
        for axis in range(3):
            columns[_NORMAL.start + axis] *= directions[:, axis]
        cos += columns[_NORMAL.start + 1]
        cos += columns[_NORMAL.start + 2]
        np.abs(cos, out=cos)
        np.maximum(cos, np.float32(MIN_INCIDENCE), out=cos)
        cos *= columns[_TEXEL_M]
        footprint = np.multiply(range_m, pixel_angle, out=columns[_TEXEL_M])
        footprint /= cos
        _, levels = np.frexp(footprint)  # floor(log2(footprint)) + 1: the sharper level is one less
        levels -= 1
        np.clip(levels, 0, MIP_LEVELS - 1, out=levels)
        size = np.right_shift(np.int32(TILE), levels)
        texture = columns[_TEXTURE].astype(np.int32)
        texture *= MIP_LEVELS
        texture += levels
        flat = np.take(self._level_offsets, texture)
        # texel coordinates at level L = floor(level-0 coordinates / 2^L), wrapped to the tile
        iv = np.floor(v_texel, out=v_texel).astype(np.int32)
        np.right_shift(iv, levels, out=iv)
        iv &= size - 1
        iv *= size
        flat += iv
        iu = np.floor(u_texel, out=u_texel).astype(np.int32)
        np.right_shift(iu, levels, out=iu)
        size -= 1
        iu &= size
        flat += iu
        rgbx = np.take(self._texels_rgbx, flat).view(np.uint8).reshape(-1, 4)
        colour = _transposed(rgbx)[:3].astype(np.float32)  # [3, N]
        colour *= columns[_COLOUR]
        # haze: blend towards the horizon colour, colour = horizon + (colour - horizon) * haze
        haze = np.multiply(range_m, np.float32(-1.0 / self.lighting.haze_m), out=columns[_TEXEL_M])
        np.exp(haze, out=haze)
        horizon = self._sky_horizon[:, None]
        colour -= horizon
        colour *= haze
        colour += horizon
        return colour

    def _sky(self, directions: np.ndarray) -> np.ndarray:
        """[3, N] float32 sky colours for world directions [N, 3]: horizon to zenith gradient."""
        up = np.sqrt(np.clip(directions[:, 2], 0.0, 1.0))
        return self._sky_horizon[:, None] + (self._sky_zenith - self._sky_horizon)[:, None] * up

    def _noise(self, noise_seed) -> np.ndarray:
        """[N] int16 sensor noise (grey: the same on the three channels, as luminance noise
        after demosaicing mostly is): a window of a per-renderer bank at a seeded offset."""
        n = len(self._pixel_index)
        if self._noise_bank is None:
            bank_rng = np.random.default_rng(np.random.SeedSequence([self.world.seed, 5]))
            bank = bank_rng.standard_normal(2 * n, np.float32) * np.float32(self.noise_std)
            self._noise_bank = np.rint(bank).astype(np.int16)
        offset = int(np.random.default_rng(noise_seed).integers(0, n))
        return self._noise_bank[offset:offset + n]

    def _finish(self, colour, labels, depth, moving, gain, noise_seed, flow) -> RenderOutput:
        H, W = self.camera.height, self.camera.width
        colour *= np.float32(gain)
        if self._vignette is not None:
            colour *= self._vignette
        if self.noise_std > 0:
            colour += self._noise(noise_seed)
        image = np.zeros((H, W, 3), np.uint8)
        channels = np.clip(colour, 0, 255, out=colour).astype(np.uint8)
        rgb8 = _transposed(channels)  # [N, 3]
        # scatter whole 3-byte pixels (one element each) rather than three channels
        pixel = np.dtype((np.void, 3))
        image.view(pixel).ravel()[self._valid_flat] = rgb8.view(pixel).ravel()
        if flow is not None:
            if self._pixel_grid is None:
                columns_rows = np.mgrid[0:H, 0:W][::-1].transpose(1, 2, 0)
                self._pixel_grid = np.ascontiguousarray(columns_rows, np.float32)
            image = _motion_blur(image, flow, self._pixel_grid)
        if self.blur_sigma > 0:
            image = cv2.GaussianBlur(image, (0, 0), self.blur_sigma)
            image *= self._valid_rgb  # 0 outside the valid area again (an order quicker than a mask)
        full_labels = np.full(H * W, UNKNOWN, np.uint8)
        full_labels[self._valid_flat] = labels
        full_depth = np.full(H * W, np.nan, np.float32)
        full_depth[self._valid_flat] = depth
        full_moving = np.zeros(H * W, bool)
        full_moving[self._valid_flat] = moving
        return RenderOutput(image, full_labels.reshape(H, W), full_depth.reshape(H, W),
                            full_moving.reshape(H, W))


def _motion_blur(image: np.ndarray, flow: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """`image` [H, W, 3] averaged along `flow` [H, W, 2] (pixels over the exposure, centred on
    each pixel); `grid` [H, W, 2] float32 holds each pixel's (column, row). Built by halving:
    step k averages two copies shifted by -+flow / 2^(k+1), so after k steps a pixel is the mean
    of 2^k samples along its flow; step k runs where the flow is longer than 2^(k-1) px (the
    samples stay at most about 1 px apart, so an edge smears instead of repeating), tile by tile
    (BLUR_TILE_PX). Applied after the sensor noise, which it smooths a little where the image
    moves (one pass instead of two)."""
    height, width = image.shape[:2]
    tiles_y, tiles_x = -(-height // BLUR_TILE_PX), -(-width // BLUR_TILE_PX)
    padded = np.zeros((tiles_y * BLUR_TILE_PX, tiles_x * BLUR_TILE_PX), np.float32)
    # the longer component stands for the length (within a factor 1.42); reduced along the rows
    # first, contiguous in memory (a reduction over the strided axes first is ten times slower)
    np.maximum(np.abs(flow[..., 0]), np.abs(flow[..., 1]), out=padded[:height, :width])
    longest = padded.reshape(tiles_y, BLUR_TILE_PX, tiles_x, BLUR_TILE_PX).max(axis=3).max(axis=1)
    blurred = image
    for step in range(1, MAX_BLUR_STEPS + 1):
        active = longest >= max(MIN_BLUR_PX, 2.0 ** (step - 1))
        if not active.any():
            break
        source, blurred = blurred, blurred.copy()
        scale = np.float32(2.0 ** -(step + 1))
        # a run of neighbouring tiles in a tile row is one window: each output pixel depends
        # only on its own map entry, so this is the tile-by-tile result in fewer, larger calls
        for ty, tx0, tx1 in _tile_runs(active):
            window = (slice(ty * BLUR_TILE_PX, (ty + 1) * BLUR_TILE_PX),
                      slice(tx0 * BLUR_TILE_PX, tx1 * BLUR_TILE_PX))
            offset = flow[window] * scale
            at = grid[window]
            copies = [cv2.remap(source, at + offset, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT),
                      cv2.remap(source, at - offset, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)]
            blurred[window] = cv2.addWeighted(copies[0], 0.5, copies[1], 0.5, 0.0)
    return blurred


def _transposed(array: np.ndarray) -> np.ndarray:
    """The transpose of a 2-D uint8 array, C-contiguous: OpenCV's blocked transpose is ~5x
    quicker than numpy's copy of array.T on the [3 or 4, N] pixel arrays here."""
    return cv2.transpose(array) if array.size else np.ascontiguousarray(array.T)


def _tile_runs(active: np.ndarray) -> list[tuple[int, int, int]]:
    """(tile row, first tile column, one past the last) of each run of consecutive True tiles
    in each row of `active` [tiles_y, tiles_x] bool."""
    padded = np.zeros((active.shape[0], active.shape[1] + 2), np.int8)
    padded[:, 1:-1] = active
    rows, edges = np.nonzero(np.diff(padded, axis=1))
    return [(int(row), int(start), int(end)) for row, start, end in zip(rows[::2], edges[::2], edges[1::2],
                                                                       strict=True)]
