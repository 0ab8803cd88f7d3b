"""Procedural, tileable surface textures (numpy noise), stored as one mip-mapped atlas.

Every texture is a square RGB tile of `TILE` x `TILE` texels that repeats seamlessly; its
physical size is `tile_m` metres (so one texel is `tile_m / TILE` m). Noise is made in the
Fourier domain (filtered white noise), which makes it periodic, hence tileable, for free.
The atlas stores every level of every texture flattened into one [M, 3] uint8 array, so a
renderer samples any texture at any level with a single gather (`TextureAtlas.flat_index`).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import cv2
import numpy as np

TILE = 512
MIP_LEVELS = 7


class Texture(IntEnum):
    """Texture ids (rows of the atlas)."""

    ASPHALT = 0
    PAINT = 1
    PAVING = 2
    CONCRETE = 3
    GRASS = 4
    BRICK_FACADE = 5
    PLASTER_FACADE = 6
    PLASTER = 7
    FENCE = 8
    FOLIAGE = 9
    BARK = 10
    METAL = 11
    SIGN = 12
    CAR_PAINT = 13
    GLASS = 14
    CLOTH = 15
    RUBBER = 16
    ROOF = 17
    CAR_LIGHT = 18
    TAIL_LIGHT = 19
    PLATE = 20
    RIM = 21
    SKIN = 22
    HAIR = 23
    DENIM = 24
    STRIPES = 25
    CHECKS = 26
    DOOR = 27
    SHOP_SIGN = 28


# Foliage is self-similar: leaves, twigs, clumps and the gaps between them give a crown the same
# contrast at every distance, where a box-filtered mip level of one tile would fade to flat green.
SELF_SIMILAR = (Texture.FOLIAGE,)

# physical tile size of each texture, metres
TILE_METRES = {
    Texture.ASPHALT: 4.0, Texture.PAINT: 4.0, Texture.PAVING: 4.0, Texture.CONCRETE: 4.0,
    Texture.GRASS: 4.0, Texture.BRICK_FACADE: 8.0, Texture.PLASTER_FACADE: 8.0,
    Texture.PLASTER: 6.0, Texture.FENCE: 2.0, Texture.FOLIAGE: 3.0, Texture.BARK: 1.0,
    Texture.METAL: 2.0, Texture.SIGN: 1.0, Texture.CAR_PAINT: 4.0, Texture.GLASS: 4.0,
    Texture.CLOTH: 1.0, Texture.RUBBER: 1.0, Texture.ROOF: 8.0, Texture.CAR_LIGHT: 0.4,
    Texture.TAIL_LIGHT: 0.4, Texture.PLATE: 0.52, Texture.RIM: 0.4, Texture.SKIN: 1.0, Texture.HAIR: 1.0,
    Texture.DENIM: 1.0, Texture.STRIPES: 1.0, Texture.CHECKS: 1.0, Texture.DOOR: 2.4, Texture.SHOP_SIGN: 4.0,
}


def fractal_noise(rng: np.random.Generator, size: int = TILE, beta: float = 2.0,
                  low_cut: float = 1.0) -> np.ndarray:
    """Tileable 1/f^beta noise, float32 [size, size], zero mean, unit standard deviation."""
    white = rng.standard_normal((size, size))
    fy = np.fft.fftfreq(size)[:, None] * size
    fx = np.fft.rfftfreq(size)[None, :] * size
    radius = np.maximum(np.hypot(fx, fy), low_cut)
    spectrum = np.fft.rfft2(white) / radius ** (beta / 2.0)
    spectrum[0, 0] = 0.0
    noise = np.fft.irfft2(spectrum, s=(size, size))
    return (noise / (noise.std() + 1e-12)).astype(np.float32)


def _colour(base_rgb, variation: np.ndarray) -> np.ndarray:
    """[S, S, 3] float32 in 0..1: a base colour (0..255) times (1 + variation)."""
    base = np.asarray(base_rgb, dtype=np.float32) / 255.0
    return base[None, None, :] * (1.0 + variation[:, :, None])


def _grid_lines(size: int, period: int, width: int, offset_rows: np.ndarray | None = None) -> np.ndarray:
    """bool [size, size]: lines of a rectangular grid (mortar, tile joints)."""
    idx = np.arange(size)
    cols = (idx[None, :] + (0 if offset_rows is None else offset_rows[:, None])) % period < width
    return cols


def _windows(size: int, period_x: int, period_y: int) -> tuple[np.ndarray, np.ndarray]:
    """(glass mask, frame mask) of a facade window pattern, bool [size, size]."""
    ys, xs = np.mgrid[0:size, 0:size]
    wx, wy = xs % period_x, ys % period_y
    margin_x, margin_y = period_x // 4, period_y // 4
    inside = ((wx >= margin_x) & (wx < period_x - margin_x)
              & (wy >= margin_y) & (wy < period_y - margin_y // 2))
    frame = inside & ((wx < margin_x + 4) | (wx >= period_x - margin_x - 4) | (wy < margin_y + 4)
                      | (wy >= period_y - margin_y // 2 - 4) | (np.abs(wx - period_x // 2) < 2))
    return inside & ~frame, frame


def _make(texture: Texture, rng: np.random.Generator) -> np.ndarray:
    """One texture tile, float32 RGB in 0..1 (before quantisation)."""
    S = TILE
    fine = fractal_noise(rng, S, beta=0.6)
    mid = fractal_noise(rng, S, beta=1.8, low_cut=4.0)
    coarse = fractal_noise(rng, S, beta=3.0)
    if texture is Texture.ASPHALT:
        # real asphalt is nearly flat at street-camera resolution: faint grain, large stains and
        # darker repair patches, a few thin cracks
        img = _colour((92, 92, 96), 0.11 * fine + 0.15 * mid + 0.12 * coarse)
        patches = fractal_noise(rng, S, beta=3.5) > 1.2
        img[patches] *= 0.8
        cracks = np.abs(fractal_noise(rng, S, beta=2.5, low_cut=3.0)) < 0.015
        img[cracks] *= 0.7
        return img
    if texture is Texture.PAINT:
        return _colour((225, 225, 220), 0.06 * fine + 0.05 * coarse)
    if texture is Texture.PAVING:  # 0.5 m square slabs with faint joints, 4 m tile = 8 slabs; stains
        slab = S // 8
        img = _colour((160, 154, 148), 0.08 * fine + 0.05 * mid + 0.10 * coarse)
        slab_tone = rng.normal(0, 0.04, (8, 8)).astype(np.float32)
        img *= 1.0 + np.kron(slab_tone, np.ones((slab, slab), np.float32))[:, :, None]
        joints = _grid_lines(S, slab, 2) | _grid_lines(S, slab, 2).T
        img[joints] *= 0.7
        return img
    if texture is Texture.CONCRETE:
        return _colour((170, 168, 162), 0.05 * fine + 0.05 * mid + 0.08 * coarse)
    if texture is Texture.GRASS:
        blades = fractal_noise(rng, S, beta=0.3)
        img = _colour((86, 128, 52), 0.55 * blades + 0.25 * mid + 0.15 * coarse)
        img[:, :, 0] *= 1.0 + 0.2 * coarse
        return img
    if texture in (Texture.BRICK_FACADE, Texture.PLASTER_FACADE):
        if texture is Texture.BRICK_FACADE:  # bricks 0.25 x 0.0625 m (16 x 4 texels per m * 64)
            brick_w, brick_h = 16, 4
            rows = np.arange(S) // brick_h
            offsets = (rows % 2) * (brick_w // 2)
            img = _colour((150, 72, 52), 0.25 * fine + 0.08 * coarse)
            tone = rng.normal(0, 0.18, (S // brick_h, S // brick_w + 1)).astype(np.float32)
            tone_map = tone[rows[:, None], ((np.arange(S)[None, :] + offsets[:, None]) // brick_w)]
            img *= 1.0 + tone_map[:, :, None]
            mortar = _grid_lines(S, brick_w, 1, offsets) | (np.arange(S)[:, None] % brick_h == 0)
            img[mortar] = np.float32([0.72, 0.70, 0.66])
        else:
            img = _colour((214, 204, 184), 0.10 * fine + 0.06 * coarse)
        glass, frame = _windows(S, S // 3, S // 3 + S // 40)
        sky_reflection = 0.35 + 0.15 * coarse[:, :, None] + 0.05 * fine[:, :, None]
        img = np.where(glass[:, :, None], np.float32([0.55, 0.62, 0.70]) * sky_reflection, img)
        img[frame] = np.float32([0.85, 0.85, 0.82])
        return img
    if texture is Texture.PLASTER:
        return _colour((200, 196, 186), 0.02 * fine + 0.03 * coarse)
    if texture is Texture.FENCE:  # vertical bars every 12.5 cm and two rails, over dark see-through
        img = _colour((70, 80, 62), 0.3 * mid + 0.2 * coarse)
        bars = _grid_lines(S, S // 16, 6)
        rails = (np.arange(S) % (S // 2) < 10)[:, None] & np.ones((1, S), bool)
        img[bars | rails] = np.float32([0.20, 0.22, 0.22])
        return img
    if texture is Texture.FOLIAGE:
        leaves = fractal_noise(rng, S, beta=1.0, low_cut=8.0)
        clusters = fractal_noise(rng, S, beta=0.8, low_cut=24.0)
        img = _colour((62, 98, 40), 0.55 * leaves + 0.3 * mid + 0.5 * fine + 0.3 * clusters)
        # clumps of leaves from 1 m down, with shadowed gaps between them: the contrast that
        # distant crowns keep in coarse mip levels
        clumps = fractal_noise(rng, S, beta=1.5, low_cut=3.0)
        img[(leaves < -0.35) | (clusters < -0.6) | (clumps < -0.5)] *= 0.2
        img[(leaves > 0.9) | (clusters > 1.0) | (clumps > 1.0)] *= 1.8
        return img
    if texture is Texture.BARK:
        streaks = np.repeat(fractal_noise(rng, S, beta=1.5)[:1], S, axis=0)
        return _colour((88, 70, 52), 0.35 * streaks + 0.3 * fine)
    if texture is Texture.METAL:
        return _colour((130, 134, 138), 0.05 * fine + 0.05 * coarse)
    if texture is Texture.SIGN:  # a red ring around white, with a dark border
        ys, xs = (np.mgrid[0:S, 0:S] - S / 2 + 0.5) / (S / 2)
        radius = np.hypot(xs, ys)
        img = np.ones((S, S, 3), np.float32) * np.float32([0.92, 0.92, 0.90])
        img[(radius > 0.62) & (radius < 0.9)] = np.float32([0.80, 0.10, 0.10])
        img[(np.abs(xs) < 0.4) & (np.abs(ys) < 0.12)] = np.float32([0.10, 0.10, 0.12])
        img[radius >= 0.9] = np.float32([0.35, 0.35, 0.38])
        return img * (1.0 + 0.03 * fine[:, :, None])
    return _make_vehicle_or_person_part(texture, rng, fine, mid, coarse)


def _make_vehicle_or_person_part(
    texture: Texture, rng: np.random.Generator, fine: np.ndarray, mid: np.ndarray, coarse: np.ndarray
) -> np.ndarray:
    """`_make` for the textures of vehicles, people and street furniture, from the tile's noise
    layers (`fine`, `mid`, `coarse`, [TILE, TILE] each)."""
    S = TILE
    if texture is Texture.CAR_PAINT:
        # the body side is the tile's first 0.68 m (87 texels) from the bottom: a dark reflected
        # ground below, a bright reflected sky band at the shoulder with buildings and trees in
        # it, door seams every 1.1 m, a crease line, handles
        rows, cols = np.arange(S)[:, None], np.arange(S)[None, :]
        wave = np.repeat(fractal_noise(rng, S, beta=2.0)[:1], S, axis=0)
        img = _colour((160, 160, 160), 0.02 * fine + 0.08 * coarse)
        img[rows < 22 + 5 * wave] *= 0.5
        band = (rows > 52 + 4 * wave) & (rows < 74 + 3 * wave)
        reflected = fractal_noise(rng, S, beta=1.6, low_cut=6.0)
        uprights = np.repeat(fractal_noise(rng, S, beta=1.0, low_cut=8.0)[:1], S, axis=0) > 0.8
        img[band] *= np.where((reflected[band] > 0.3) | uprights[band], 1.0, 1.6)[:, None]
        img[(rows < 52) & uprights] *= 0.75
        door = int(S * 1.1 / 4.0)
        u_in_door, v_in_band = cols % door, rows % (S // 4)
        img[np.broadcast_to(u_in_door < 2, (S, S))] *= 0.45
        img[np.broadcast_to(rows % (S // 8) < 2, (S, S))] *= 0.7
        img[(u_in_door > 40) & (u_in_door < 58) & (v_in_band > 44) & (v_in_band < 50)] *= 0.4
        return img
    if texture is Texture.GLASS:  # dark glass reflecting sky, trees and buildings
        streaks = np.repeat(fractal_noise(rng, S, beta=1.2)[:1], S, axis=0)
        reflected = fractal_noise(rng, S, beta=2.5, low_cut=4.0)
        img = _colour((40, 48, 58), 0.2 * coarse + 0.05 * fine)
        img[reflected > 0.4] = np.float32([0.55, 0.62, 0.72])
        img[(reflected > 0.1) & (reflected <= 0.4)] *= 1.7
        img[streaks > 1.0] = np.float32([0.75, 0.8, 0.85])
        return img
    if texture is Texture.CLOTH:  # weave and folds
        return _colour((180, 180, 180), 0.35 * fine + 0.3 * mid)
    if texture is Texture.DENIM:
        return _colour((150, 160, 190), 0.4 * fine + 0.2 * mid + 0.1 * coarse)
    if texture is Texture.STRIPES:  # 4 cm stripes
        stripes = (np.arange(S)[:, None] // (S // 25)) % 2 == 0
        img = _colour((200, 200, 200), 0.15 * fine + 0.1 * mid) * np.ones((1, S, 1), np.float32)
        img[np.broadcast_to(stripes, (S, S))] *= 0.3
        return img
    if texture is Texture.CHECKS:  # 8 cm checks with thin lines
        ys, xs = np.mgrid[0:S, 0:S] // (S // 12)
        img = _colour((200, 200, 200), 0.12 * fine + 0.1 * mid)
        img[(ys + xs) % 2 == 0] *= 0.45
        img[(np.arange(S)[:, None] % (S // 12) < 3) | (np.arange(S)[None, :] % (S // 12) < 3)] *= 0.5
        return img
    if texture is Texture.DOOR:  # a 1.2 x 2.3 m door (lower left of the 2.4 m tile): frame, glass, handle
        img = _colour((120, 80, 50), 0.15 * fine + 0.1 * mid)
        ys, xs = np.arange(S)[:, None] / S * 2.4, np.arange(S)[None, :] / S * 2.4  # row 0 at the bottom
        pane = (np.abs(xs - 0.6) > 0.05) & (xs > 0.12) & (xs < 1.08)
        img[pane & (ys > 1.2) & (ys < 2.15)] = np.float32([0.25, 0.3, 0.36])
        img[pane & (ys > 0.15) & (ys < 1.05)] *= 0.7
        img[(xs > 0.95) & (xs < 1.05) & (ys > 1.0) & (ys < 1.1)] = np.float32([0.8, 0.8, 0.75])
        return img
    if texture is Texture.SHOP_SIGN:  # a board with a border and a line of blocky letters
        img = _colour((200, 200, 200), 0.05 * fine)
        ys, xs = np.arange(S)[:, None] / S * 4.0, np.arange(S)[None, :] / S * 4.0
        letters = (ys > 0.15) & (ys < 0.45) & ((xs * 5) % 1 < 0.6)
        letters &= fractal_noise(rng, S, beta=0.0)[:1, :] > -0.6
        img[letters] = np.float32([0.95, 0.95, 0.9])
        border = np.broadcast_to((ys < 0.05) | ((ys > 0.55) & (ys < 0.6)), (S, S))
        img[border] = np.float32([0.15, 0.15, 0.15])
        return img
    if texture is Texture.SKIN:
        return _colour((220, 175, 140), 0.08 * fine + 0.1 * coarse)
    if texture is Texture.HAIR:
        return _colour((60, 45, 35), 0.3 * fine + 0.2 * mid)
    if texture is Texture.CAR_LIGHT:  # a reflector bowl: bright centre, dark ring, chrome rim
        ys, xs = (np.mgrid[0:S, 0:S] - S / 2 + 0.5) / (S / 2)
        radius = np.hypot(xs, ys)
        img = np.full((S, S, 3), 0.55, np.float32)
        img[radius < 0.75] = np.float32([0.35, 0.36, 0.38])
        img[radius < 0.45] = np.float32([0.97, 0.97, 0.92])
        img[radius >= 0.92] = np.float32([0.15, 0.15, 0.16])
        return img * (1.0 + 0.03 * fine[:, :, None])
    if texture is Texture.TAIL_LIGHT:
        img = _colour((190, 30, 25), 0.05 * fine)
        img[(np.arange(S) % (S // 4)) < S // 16] = np.float32([0.35, 0.05, 0.05])
        img[:, (np.arange(S) % (S // 3)) < S // 20] = np.float32([0.9, 0.75, 0.6])
        return img
    if texture is Texture.PLATE:  # white plate, dark border, seven dark characters
        img = np.full((S, S, 3), 0.9, np.float32)
        ys, xs = np.mgrid[0:S, 0:S] / S
        glyph = (xs - 0.08) % (0.84 / 7)
        characters = (xs > 0.08) & (xs < 0.92) & (ys > 0.38) & (ys < 0.62) & (glyph < 0.07)
        characters &= ~((glyph > 0.02) & (glyph < 0.05) & (np.abs(ys - 0.5) < 0.06 + 0.04 * (glyph > 0.035)))
        img[characters] = np.float32([0.1, 0.1, 0.12])
        img[(ys < 0.3) | (ys > 0.7)] = np.float32([0.2, 0.2, 0.22])
        img[(xs < 0.03) | (xs > 0.97)] = np.float32([0.2, 0.2, 0.22])
        return img
    if texture is Texture.RIM:  # five-spoke alloy rim in a dark tyre
        ys, xs = (np.mgrid[0:S, 0:S] - S / 2 + 0.5) / (S / 2)
        radius, angle = np.hypot(xs, ys), np.arctan2(ys, xs)
        img = np.full((S, S, 3), 0.12, np.float32)
        rim = radius < 0.7
        img[rim] = np.float32([0.25, 0.25, 0.27])
        spokes = rim & (np.cos(5 * angle) > 0.6)
        img[spokes | (rim & (radius > 0.62)) | (radius < 0.15)] = np.float32([0.72, 0.73, 0.75])
        return img
    if texture is Texture.RUBBER:
        return _colour((30, 30, 32), 0.1 * fine)
    if texture is Texture.ROOF:
        return _colour((110, 100, 96), 0.3 * fine + 0.1 * coarse)
    raise ValueError(f"no generator for texture {texture!r}")


@dataclass(frozen=True)
class TextureAtlas:
    """All textures and their mip levels, flattened.

    Attributes:
        texels: [M, 3] uint8 RGB of every level of every texture.
        level_offsets: [T, MIP_LEVELS] int64, where level L of texture t starts in `texels`.
        texel_m: [T] float32, level-0 texel size of each texture, metres.
    """

    texels: np.ndarray
    level_offsets: np.ndarray
    texel_m: np.ndarray

    def flat_index(self, texture_ids: np.ndarray, uv_texels: np.ndarray, levels: np.ndarray) -> np.ndarray:
        """Rows of `texels` for [N] texture ids, [N, 2] level-0 texel coordinates, [N] mip levels."""
        sizes = TILE >> levels
        scale = np.ldexp(np.float32(1.0), -levels).astype(np.float32)
        iu = np.floor(uv_texels[:, 0] * scale).astype(np.int64) & (sizes - 1)
        iv = np.floor(uv_texels[:, 1] * scale).astype(np.int64) & (sizes - 1)
        return self.level_offsets[texture_ids, levels] + iv * sizes + iu


def build_atlas(rng: np.random.Generator) -> TextureAtlas:
    """Generate every `Texture` (deterministic for a given generator state) with its mip chain."""
    chunks, offsets, cursor = [], np.zeros((len(Texture), MIP_LEVELS), np.int64), 0
    for texture in Texture:
        level = np.clip(_make(texture, rng) * 255.0, 0, 255).astype(np.float32)
        detail = level.std(axis=(0, 1))
        for index in range(MIP_LEVELS):
            offsets[texture, index] = cursor
            if texture in SELF_SIMILAR and index:  # each level as contrasted as the finest
                mean = level.mean(axis=(0, 1))
                level = mean + (level - mean) * (detail / np.maximum(level.std(axis=(0, 1)), 1e-6))
            quantised = np.clip(np.rint(level), 0, 255).astype(np.uint8).reshape(-1, 3)
            chunks.append(quantised)
            cursor += len(quantised)
            if index + 1 < MIP_LEVELS:  # 2x2 box filter keeps the tile periodic
                level = cv2.resize(level, (level.shape[1] // 2, level.shape[0] // 2),
                                   interpolation=cv2.INTER_AREA)
    texel_m = np.array([TILE_METRES[t] / TILE for t in Texture], np.float32)
    return TextureAtlas(np.concatenate(chunks), offsets, texel_m)
