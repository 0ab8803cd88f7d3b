"""A street world generated from a seed: a grid of city blocks separated by roads.

World frame: z up, x east, y north, metres; the ground (road surface) is z = 0. Road i of the
x family runs north-south along x = i * pitch (i = 0..blocks_x), likewise for y. Block (i, j)
is the raised slab between roads i, i+1 and j, j+1: a curb strip and a sidewalk ring around
grass, holding buildings, walls, fences, hedges and trees; poles, street lights, signs and trees
stand on the sidewalk; parked cars stand at the road edges.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from semvo.sim.agents import car_template
from semvo.sim.labels import SimClass as C
from semvo.sim.meshes import Mesh, MeshBuilder, yaw_matrix
from semvo.sim.textures import Texture as T

SLAB_HEIGHT_M = 0.12  # sidewalk and grass above the road
MARKING_HEIGHT_M = 0.01  # paint above the road (no coplanar surfaces)
CURB_WIDTH_M = 0.25
FAR_GROUND_M = 3000.0


@dataclass(frozen=True)
class WorldParams:
    """How a world is laid out (all lengths in metres)."""

    blocks_x: int = 5
    """number of blocks east-west"""
    blocks_y: int = 5
    """number of blocks north-south"""
    block_size_m: float = 70.0
    """slab size of a block (curb to curb)"""
    road_width_m: float = 11.0
    """curb to curb width of every road (two lanes and parking on both sides)"""
    sidewalk_width_m: float = 3.5
    """sidewalk width, curb included"""
    parked_cars_per_100m: float = 4.0
    """parked cars along each road edge, per 100 m"""
    block_kinds: tuple[float, float, float] = (0.55, 0.3, 0.15)
    """probabilities of an urban (buildings), campus and park block"""

    @property
    def pitch_m(self) -> float:
        return self.block_size_m + self.road_width_m

    @property
    def extent_m(self) -> tuple[float, float]:
        return self.blocks_x * self.pitch_m, self.blocks_y * self.pitch_m


@dataclass(frozen=True)
class World:
    """The static world: one mesh plus the layout that paths are planned on."""

    params: WorldParams
    seed: int
    mesh: Mesh
    block_kinds: np.ndarray = field(repr=False)
    """[blocks_x, blocks_y] int: 0 urban, 1 campus, 2 park"""

    def block_slab(self, i: int, j: int) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1) of block (i, j)'s raised slab (its curb line)."""
        p, w = self.params.pitch_m, self.params.road_width_m / 2
        return i * p + w, j * p + w, (i + 1) * p - w, (j + 1) * p - w

    def group_slab(self, i0: int, j0: int, i1: int, j1: int) -> tuple[float, float, float, float]:
        """The rectangle spanning blocks i0..i1, j0..j1 (inclusive), curb lines outside."""
        x0, y0, _, _ = self.block_slab(i0, j0)
        _, _, x1, y1 = self.block_slab(i1, j1)
        return x0, y0, x1, y1


def generate_world(params: WorldParams, seed: int) -> World:
    """Build the world of `params` deterministically from `seed`."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
    builder = MeshBuilder()
    kinds = rng.choice(3, size=(params.blocks_x, params.blocks_y), p=list(params.block_kinds))
    world = World(params, seed, Mesh.concatenate([]), kinds)
    _ground(builder, params)
    for i in range(params.blocks_x):
        for j in range(params.blocks_y):
            _block(builder, world, i, j, int(kinds[i, j]), rng)
    _road_markings(builder, params)
    _parked_cars(builder, world, rng)
    return World(params, seed, builder.build(), kinds)


def _ground(b: MeshBuilder, p: WorldParams) -> None:
    w = p.road_width_m / 2
    ex, ey = p.extent_m
    b.add_rect(-w, -w, ex + w, ey + w, 0.0, C.ROAD, T.ASPHALT)
    F = FAR_GROUND_M
    for x0, y0, x1, y1 in ((-F, -F, ex + F, -w), (-F, ey + w, ex + F, ey + F),
                           (-F, -w, -w, ey + w), (ex + w, -w, ex + F, ey + w)):
        b.add_rect(x0, y0, x1, y1, 0.0, C.TERRAIN, T.GRASS)


def _ring(b: MeshBuilder, outer, inset: float, z: float, class_id: int, texture: T) -> None:
    """A rectangular ring from `outer` (x0, y0, x1, y1) inwards by `inset`, as 4 quads."""
    x0, y0, x1, y1 = outer
    b.add_rect(x0, y0, x1, y0 + inset, z, class_id, texture)
    b.add_rect(x0, y1 - inset, x1, y1, z, class_id, texture)
    b.add_rect(x0, y0 + inset, x0 + inset, y1 - inset, z, class_id, texture)
    b.add_rect(x1 - inset, y0 + inset, x1, y1 - inset, z, class_id, texture)


def _sides(slab, inset: float):
    """For each of a rectangle's 4 sides: (start xy, unit direction along, inward normal, length),
    on the line `inset` inside the rectangle, counter-clockwise."""
    x0, y0, x1, y1 = slab
    x0, y0, x1, y1 = x0 + inset, y0 + inset, x1 - inset, y1 - inset
    return [((x0, y0), (1.0, 0.0), (0.0, 1.0), x1 - x0), ((x1, y0), (0.0, 1.0), (-1.0, 0.0), y1 - y0),
            ((x1, y1), (-1.0, 0.0), (0.0, -1.0), x1 - x0), ((x0, y1), (0.0, -1.0), (1.0, 0.0), y1 - y0)]


def _block(b: MeshBuilder, world: World, i: int, j: int, kind: int, rng: np.random.Generator) -> None:
    p = world.params
    slab = world.block_slab(i, j)
    x0, y0, x1, y1 = slab
    z = SLAB_HEIGHT_M
    # slab: curb faces, curb strip, sidewalk ring, grass
    for corners, outward in ((((x0, y0, 0), (x1, y0, 0), (x1, y0, z), (x0, y0, z)), (0, -1, 0)),
                             (((x1, y0, 0), (x1, y1, 0), (x1, y1, z), (x1, y0, z)), (1, 0, 0)),
                             (((x1, y1, 0), (x0, y1, 0), (x0, y1, z), (x1, y1, z)), (0, 1, 0)),
                             (((x0, y1, 0), (x0, y0, 0), (x0, y0, z), (x0, y1, z)), (-1, 0, 0))):
        corners = np.array(corners, float)
        along = np.linalg.norm(corners[1] - corners[0])
        b.add_quad(corners, [[0, 0], [along, 0], [along, z], [0, z]], C.CURB, T.CONCRETE, outward=outward)
    _ring(b, slab, CURB_WIDTH_M, z, C.CURB, T.CONCRETE)
    inner = (x0 + CURB_WIDTH_M, y0 + CURB_WIDTH_M, x1 - CURB_WIDTH_M, y1 - CURB_WIDTH_M)
    _ring(b, inner, p.sidewalk_width_m - CURB_WIDTH_M, z, C.SIDEWALK, T.PAVING)
    s = p.sidewalk_width_m
    b.add_rect(x0 + s, y0 + s, x1 - s, y1 - s, z, C.TERRAIN, T.GRASS)
    _street_furniture(b, slab, kind, rng)
    lot = (x0 + s, y0 + s, x1 - s, y1 - s)
    if kind == 0:
        _urban_lot(b, lot, rng)
    elif kind == 1:
        _campus_lot(b, lot, rng)
    else:
        _park_lot(b, lot, rng)


def _tree(b: MeshBuilder, x: float, y: float, rng: np.random.Generator, scale: float = 1.0) -> None:
    z = SLAB_HEIGHT_M
    height = scale * rng.uniform(2.2, 3.2)
    trunk = (0.3 * scale, 0.3 * scale, height + 0.5)
    b.add_box((x, y, z), trunk, rng.uniform(0, np.pi), C.VEGETATION, T.BARK)
    radius = scale * rng.uniform(1.6, 2.6)
    tint = (rng.uniform(0.8, 1.15), rng.uniform(0.85, 1.15), rng.uniform(0.7, 1.1))
    b.add_blob((x, y, z + height + radius * 0.8), (radius, radius, radius * rng.uniform(0.8, 1.1)),
               rng, C.VEGETATION, T.FOLIAGE, tint)


def _street_light(b: MeshBuilder, x: float, y: float, to_road, rng: np.random.Generator) -> None:
    z = SLAB_HEIGHT_M
    height = rng.uniform(5.5, 8.0)
    yaw = np.arctan2(to_road[1], to_road[0])
    b.add_box((x, y, z), (0.16, 0.16, height), yaw, C.POLE, T.METAL)
    arm = 1.6
    cx, cy = x + to_road[0] * arm / 2, y + to_road[1] * arm / 2
    b.add_box((cx, cy, z + height - 0.12), (arm, 0.1, 0.1), yaw, C.POLE, T.METAL)
    lx, ly = x + to_road[0] * arm, y + to_road[1] * arm
    b.add_box((lx, ly, z + height - 0.3), (0.6, 0.3, 0.18), yaw, C.POLE, T.METAL, (1.2, 1.2, 1.1))


def _sign(b: MeshBuilder, x: float, y: float, facing, rng: np.random.Generator) -> None:
    z = SLAB_HEIGHT_M
    yaw = np.arctan2(facing[1], facing[0])
    b.add_box((x, y, z), (0.08, 0.08, 2.3), yaw, C.POLE, T.METAL)
    b.add_box((x + 0.06 * facing[0], y + 0.06 * facing[1], z + 2.0), (0.04, 0.7, 0.7), yaw,
              C.TRAFFIC_SIGN, T.SIGN)


def _street_furniture(b: MeshBuilder, slab, kind: int, rng: np.random.Generator) -> None:
    """Lights, trees and signs along the curb side of the sidewalk (0.6 m from the curb)."""
    tree_lined = kind != 0 or rng.random() < 0.5
    for start, along, inward, length in _sides(slab, 0.6):
        to_road = (-inward[0], -inward[1])
        light_every = rng.uniform(22, 32)
        for d in np.arange(rng.uniform(4, 10), length - 4, light_every):
            _street_light(b, start[0] + along[0] * d, start[1] + along[1] * d, to_road, rng)
        if tree_lined:
            for d in np.arange(rng.uniform(9, 14), length - 8, rng.uniform(10, 15)):
                if min(abs((d - 4) % light_every), abs(d % light_every - light_every)) < 2.0:
                    continue
                _tree(b, start[0] + along[0] * d, start[1] + along[1] * d, rng, 0.9)
        if rng.random() < 0.7:
            d = length - 2.0
            _sign(b, start[0] + along[0] * d, start[1] + along[1] * d, (-along[0], -along[1]), rng)


def _facade(rng: np.random.Generator):
    if rng.random() < 0.5:
        return T.BRICK_FACADE, (rng.uniform(0.8, 1.2), rng.uniform(0.8, 1.1), rng.uniform(0.8, 1.1))
    tone = rng.uniform(0.75, 1.1)
    return T.PLASTER_FACADE, (tone * rng.uniform(0.9, 1.1), tone, tone * rng.uniform(0.85, 1.05))


def _urban_lot(b: MeshBuilder, lot, rng: np.random.Generator) -> None:
    """Buildings along the lot's edges, gaps closed by walls or fences."""
    for start, along, inward, length in _sides(lot, 0.0):
        d = 0.0
        while d < length - 6:
            width = min(rng.uniform(14, 30), length - d)
            depth, height = rng.uniform(10, 16), rng.uniform(7, 26)
            setback = rng.uniform(0.3, 3.0)
            centre_d = d + width / 2
            cx = start[0] + along[0] * centre_d + inward[0] * (setback + depth / 2)
            cy = start[1] + along[1] * centre_d + inward[1] * (setback + depth / 2)
            texture, tint = _facade(rng)
            b.add_box((cx, cy, SLAB_HEIGHT_M), (width, depth, height), np.arctan2(along[1], along[0]),
                      C.BUILDING, texture, tint, top_texture=T.ROOF)
            _street_front(b, start, along, inward, d, width, setback, rng)
            d += width
            gap = rng.uniform(0, 8) if rng.random() < 0.4 else 0.0
            if gap > 2:
                # Clipped to the lot's side: past its end the wall would cross the sidewalk.
                _barrier(b, start, along, inward, d, min(gap, length - d), rng)
            d += gap


def _street_front(b: MeshBuilder, start, along, inward, d: float, width: float, setback: float,
                  rng: np.random.Generator) -> None:
    """Doors and, on some buildings, shop signs above them, on the street face of the building
    `width` long from distance `d` along a lot edge, `setback` behind it."""
    yaw = np.arctan2(along[1], along[0])
    for offset in np.arange(rng.uniform(1.5, 4.0), width - 1.5, rng.uniform(5.0, 9.0)):
        x = start[0] + along[0] * (d + offset) + inward[0] * (setback - 0.03)
        y = start[1] + along[1] * (d + offset) + inward[1] * (setback - 0.03)
        b.add_box((x, y, SLAB_HEIGHT_M), (1.2, 0.06, 2.3), yaw, C.BUILDING, T.DOOR,
                  (rng.uniform(0.6, 1.2), rng.uniform(0.6, 1.0), rng.uniform(0.5, 1.0)))
        if rng.random() < 0.5:
            b.add_box((x, y, SLAB_HEIGHT_M + 2.7), (rng.uniform(2.0, 4.0), 0.1, 0.6), yaw, C.BUILDING,
                      T.SHOP_SIGN, rng.uniform(0.3, 1.1, 3))


def _barrier(b: MeshBuilder, start, along, inward, d: float, length: float, rng: np.random.Generator,
             offset: float = 0.3) -> None:
    """A wall, fence or hedge of `length` along a lot edge, from distance `d`; none when `length`
    is under 0.5 m (its random draws are still made, so the rest of the world stays the same)."""
    centre = d + length / 2
    cx = start[0] + along[0] * centre + inward[0] * offset
    cy = start[1] + along[1] * centre + inward[1] * offset
    yaw = np.arctan2(along[1], along[0])
    choice, tint = rng.random(), (1.0, 1.0, 1.0)
    if choice < 0.4:
        tint = (rng.uniform(0.8, 1.1),) * 3
        size, class_id, texture = (length, 0.3, rng.uniform(1.2, 2.6)), C.WALL, T.PLASTER
    elif choice < 0.7:
        size, class_id, texture = (length, 0.06, rng.uniform(1.1, 1.8)), C.FENCE, T.FENCE
    else:
        size, class_id, texture = (length, 0.9, rng.uniform(0.8, 1.4)), C.VEGETATION, T.FOLIAGE
    if length >= 0.5:
        b.add_box((cx, cy, SLAB_HEIGHT_M), size, yaw, class_id, texture, tint)


def _scatter_trees(b: MeshBuilder, lot, count: int, rng: np.random.Generator, margin: float = 3.0,
                   keep_out=None) -> None:
    x0, y0, x1, y1 = lot
    for _ in range(count):
        x, y = rng.uniform(x0 + margin, x1 - margin), rng.uniform(y0 + margin, y1 - margin)
        if keep_out is not None and (keep_out[0] - 3 < x < keep_out[2] + 3
                                     and keep_out[1] - 3 < y < keep_out[3] + 3):
            continue
        _tree(b, x, y, rng, rng.uniform(0.9, 1.5))


def _campus_lot(b: MeshBuilder, lot, rng: np.random.Generator) -> None:
    """One or two large buildings set back on lawns, trees, walls and hedges on the edges."""
    x0, y0, x1, y1 = lot
    setback = rng.uniform(8, 14)
    bx0, by0, bx1, by1 = x0 + setback, y0 + setback, x1 - setback, y1 - setback
    texture, tint = _facade(rng)
    if rng.random() < 0.5:
        size = (bx1 - bx0, by1 - by0, rng.uniform(10, 20))
        b.add_box(((bx0 + bx1) / 2, (by0 + by1) / 2, SLAB_HEIGHT_M), size,
                  0.0, C.BUILDING, texture, tint, top_texture=T.ROOF)
    else:
        mid = (bx0 + bx1) / 2
        for a, c in ((bx0, mid - 4), (mid + 4, bx1)):
            b.add_box(((a + c) / 2, (by0 + by1) / 2, SLAB_HEIGHT_M), (c - a, by1 - by0, rng.uniform(8, 22)),
                      0.0, C.BUILDING, texture, tint, top_texture=T.ROOF)
    _scatter_trees(b, lot, int(rng.integers(6, 14)), rng, keep_out=(bx0, by0, bx1, by1))
    for start, along, inward, length in _sides(lot, 0.0):
        d = rng.uniform(0, 10)
        while d < length - 8:
            seg = rng.uniform(6, 20)
            if rng.random() < 0.6:
                _barrier(b, start, along, inward, d, min(seg, length - d - 2), rng, offset=0.6)
            d += seg + rng.uniform(3, 12)


def _park_lot(b: MeshBuilder, lot, rng: np.random.Generator) -> None:
    """Trees and hedges behind a fence with gaps."""
    _scatter_trees(b, lot, int(rng.integers(14, 28)), rng)
    for start, along, inward, length in _sides(lot, 0.0):
        d = 2.0
        while d < length - 6:
            seg = min(rng.uniform(10, 25), length - d - 2)
            yaw = np.arctan2(along[1], along[0])
            centre = d + seg / 2
            b.add_box((start[0] + along[0] * centre + inward[0] * 0.3, start[1] + along[1] * centre
                       + inward[1] * 0.3, SLAB_HEIGHT_M), (seg, 0.06, 1.3), yaw, C.FENCE, T.FENCE)
            d += seg + rng.uniform(3, 6)
        for _ in range(int(rng.integers(1, 3))):
            d0 = rng.uniform(4, length - 12)
            _barrier(b, start, along, inward, d0, rng.uniform(4, 10), rng, offset=2.5)


def _road_markings(b: MeshBuilder, p: WorldParams) -> None:
    """Dashed centre lines, edge lines and zebra crosswalks on every road segment."""
    w, pitch, s = p.road_width_m / 2, p.pitch_m, p.sidewalk_width_m
    z = MARKING_HEIGHT_M
    for axis in (0, 1):
        count_roads, count_blocks = (p.blocks_x, p.blocks_y) if axis == 0 else (p.blocks_y, p.blocks_x)
        for road in range(count_roads + 1):
            centre = road * pitch
            for seg in range(count_blocks):
                a, c = seg * pitch + w, (seg + 1) * pitch - w  # along-road extent between crossings

                def rect(u0, v0, u1, v1, class_id, axis=axis, centre=centre):
                    """Paint from u0..u1 across the road (from its centre line), v0..v1 along it."""
                    if axis == 0:  # road along y at x = centre
                        b.add_rect(centre + u0, v0, centre + u1, v1, z, class_id, T.PAINT)
                    else:
                        b.add_rect(v0, centre + u0, v1, centre + u1, z, class_id, T.PAINT)

                for v0 in np.arange(a + s + 1.0, c - s - 3.0, 9.0):
                    rect(-0.07, v0, 0.07, v0 + 3.0, C.LANE_MARKING)
                for side in (-1, 1):
                    u = side * (w - 2.3)
                    rect(u - 0.07, a + s + 0.5, u + 0.07, c - s - 0.5, C.LANE_MARKING)
                for v0, v1 in ((a + 0.4, a + s - 0.4), (c - s + 0.4, c - 0.4)):
                    for u0 in np.arange(-w + 0.6, w - 0.9, 1.0):
                        rect(u0, v0, u0 + 0.5, v1, C.CROSSWALK)


def _parked_cars(b: MeshBuilder, world: World, rng: np.random.Generator) -> None:
    p = world.params
    mean_gap = 100.0 / max(p.parked_cars_per_100m, 1e-6)
    for i in range(p.blocks_x):
        for j in range(p.blocks_y):
            for start, along, _inward, length in _sides(world.block_slab(i, j), -1.15):
                d = p.sidewalk_width_m + 4.0 + rng.exponential(mean_gap / 2)
                while d < length - p.sidewalk_width_m - 4.0:
                    x, y = start[0] + along[0] * d, start[1] + along[1] * d
                    yaw = np.arctan2(along[1], along[0]) + (np.pi if rng.random() < 0.5 else 0.0)
                    car = car_template(rng).mesh
                    upward = car.normals[:, 2] > -0.5  # a parked car's bottom faces are never seen
                    b.add_mesh(car.subset(upward).transformed(yaw_matrix(yaw), (x, y, 0.0)))
                    d += 5.5 + rng.exponential(mean_gap)
