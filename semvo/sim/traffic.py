"""Spawning the agents of a world: pedestrians on sidewalks and crosswalks (alone or in groups,
walking or standing), cyclists near the curb, cars in the lanes, and the crowd on the camera's
own sidewalk (walkers both ways, groups, people crossing it, a group walking along with the
camera at its speed). Deterministic from the seed; the world and the camera path do not depend
on the agents (the static twin of a run has the same world, path and noise).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from semvo.sim.agents import TEMPLATES, Agent, AgentKind, AgentSet
from semvo.sim.motion import CameraMotion
from semvo.sim.paths import LoopPath, ShuttlePath
from semvo.sim.world import SLAB_HEIGHT_M, World

PEDESTRIAN_INSETS_M = (1.0, 3.25)  # walking lines, metres from the curb (the robot walks 2.15)
# offsets (m) of the camera path's walking lines beside it (> 0 towards the curb)
SIDE_LINES_M = (1.1, -1.05)
# where the members of the escort walk, relative to the camera: (lateral m, > 0 towards the curb;
# along m, > 0 ahead), in the order they join
ESCORT_PLACES = ((0.0, 2.2), (1.0, 0.9), (-1.0, -0.4), (1.05, -1.9), (-1.0, 2.6), (0.0, -2.6))
GROUP_SIZES = (2, 3, 4)


@dataclass(frozen=True)
class AgentDensity:
    """How many agents of each kind: per block of the world, or per 100 m of the camera's path
    (`path_*`), or a number (`escort`)."""

    pedestrians: float = 0.0
    """pedestrians walking around a block on its sidewalk"""
    crossing: float = 0.0
    """pedestrians walking to and fro over a crosswalk"""
    cyclists: float = 0.0
    """cyclists riding around a block near the curb"""
    cars: float = 0.0
    """cars driving around one or more blocks in the lanes"""
    standing: float = 0.0
    """people standing still on a block's sidewalk"""
    groups: float = 0.0
    """groups of 2-4 people walking together around a block"""
    path_walkers: float = 0.0
    """per 100 m of the camera's loop: people walking beside its line, either way"""
    path_groups: float = 0.0
    """per 100 m of the camera's loop: groups of 2-4 walking beside its line, either way"""
    path_standing: float = 0.0
    """per 100 m of the camera's loop: people standing beside its line"""
    path_crossers: float = 0.0
    """per 100 m of the camera's loop: people walking to and fro across its sidewalk"""
    escort: float = 0.0
    """people walking along with the camera at its speed (rounded; at most len(ESCORT_PLACES))"""

    def scaled(self, factor: float) -> AgentDensity:
        """Every rate times `factor` (>= 0; 0 = no agents at all)."""
        if not (np.isfinite(factor) and factor >= 0):
            raise ValueError(f"agent density factor must be finite and >= 0, got {factor}")
        return AgentDensity(*(getattr(self, f.name) * factor for f in fields(self)))


def _count(rate: float, rng: np.random.Generator) -> int:
    return int(rng.poisson(rate)) if rate > 0 else 0


def offset_loop(path: LoopPath, offset_m: float) -> LoopPath:
    """The loop parallel to `path`, `offset_m` outside it (inside when negative), same direction
    (its corner radius at least 0.2 m: tighter, a walker would turn on the spot)."""
    return LoopPath(path.x0 - offset_m, path.y0 - offset_m, path.x1 + offset_m, path.y1 + offset_m,
                    max(path.radius + offset_m, 0.2), path.clockwise)


def arc_length_near(path: LoopPath, xy: np.ndarray) -> float:
    """The arc length (m) of the point of `path` nearest to `xy` [2] (to about 2 cm)."""
    s = np.linspace(0.0, path.length, int(path.length / 0.02) + 1)
    points, _ = path.evaluate(s)
    return float(s[np.argmin(np.sum((points - xy) ** 2, axis=1))])


class _Spawner:
    """Adds agents with their templates and gait phases, drawing from one generator."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.agents: list[Agent] = []

    def add(self, kind: AgentKind, path, speed: float, base: float, s0: float | None = None) -> None:
        rng = self.rng
        s0 = float(rng.uniform(0, path.length)) if s0 is None else s0
        self.agents.append(Agent(kind, path, speed, s0, base, TEMPLATES[kind](rng),
                                 float(rng.uniform(0, 2 * np.pi))))

    def group(self, path_at, speed: float, s0: float, spread_m: float = 0.45) -> None:
        """2-4 pedestrians side by side and a little staggered; `path_at(lateral offset)` gives
        each member's path."""
        rng = self.rng
        size = int(rng.choice(GROUP_SIZES))
        laterals = (np.arange(size) - (size - 1) / 2) * spread_m * 2 / max(size - 1, 1)
        for lateral in laterals:
            path = path_at(float(lateral + rng.uniform(-0.05, 0.05)))
            self.add(AgentKind.PEDESTRIAN, path, speed, SLAB_HEIGHT_M,
                     (s0 + float(rng.uniform(-0.6, 0.6))) % path.length)


def spawn_agents(world: World, density: AgentDensity, seed: int, camera: CameraMotion) -> AgentSet:
    """Agents for every block of `world` and along the camera's path at `density`,
    deterministic from `seed`."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 2]))
    spawner = _Spawner(rng)
    p = world.params
    w = p.road_width_m / 2

    for i in range(p.blocks_x):
        for j in range(p.blocks_y):
            x0, y0, x1, y1 = world.block_slab(i, j)

            def sidewalk_loop(inset: float, clockwise: bool, x0=x0, y0=y0, x1=x1, y1=y1) -> LoopPath:
                return LoopPath(x0 + inset, y0 + inset, x1 - inset, y1 - inset, 1.0, clockwise)

            def walking_line() -> float:
                return PEDESTRIAN_INSETS_M[int(rng.integers(2))] + rng.uniform(-0.15, 0.15)

            for _ in range(_count(density.pedestrians, rng)):
                path = sidewalk_loop(walking_line(), bool(rng.random() < 0.5))
                spawner.add(AgentKind.PEDESTRIAN, path, rng.uniform(0.9, 1.6), SLAB_HEIGHT_M)
            for _ in range(_count(density.cyclists, rng)):
                path = LoopPath(x0 - 2.6, y0 - 2.6, x1 + 2.6, y1 + 2.6, 4.0, False)
                spawner.add(AgentKind.CYCLIST, path, rng.uniform(3.0, 6.0), 0.0)
            for _ in range(_count(density.crossing, rng)):
                inset = PEDESTRIAN_INSETS_M[int(rng.integers(2))] - 0.15
                side = int(rng.integers(4))
                if side == 0:  # crossing the road west of the block, near its south-west corner
                    path = ShuttlePath(x0, y0 + inset, x0 - 2 * w, y0 + inset)
                elif side == 1:
                    path = ShuttlePath(x1, y1 - inset, x1 + 2 * w, y1 - inset)
                elif side == 2:
                    path = ShuttlePath(x0 + inset, y0, x0 + inset, y0 - 2 * w)
                else:
                    path = ShuttlePath(x1 - inset, y1, x1 - inset, y1 + 2 * w)
                spawner.add(AgentKind.PEDESTRIAN, path, rng.uniform(0.9, 1.4), 0.0)
            for _ in range(_count(density.cars, rng)):
                i1 = min(i + int(rng.integers(0, 2)), p.blocks_x - 1)
                j1 = min(j + int(rng.integers(0, 2)), p.blocks_y - 1)
                gx0, gy0, gx1, gy1 = world.group_slab(i, j, i1, j1)
                clockwise = bool(rng.random() < 0.5)
                lane = (w - 2.0) if clockwise else (w + 2.0)  # right-hand traffic
                path = LoopPath(gx0 - lane, gy0 - lane, gx1 + lane, gy1 + lane, 6.0, clockwise)
                spawner.add(AgentKind.CAR, path, rng.uniform(4.0, 9.0), 0.0)
            for _ in range(_count(density.standing, rng)):
                spawner.add(AgentKind.PEDESTRIAN, sidewalk_loop(walking_line(), False), 0.0, SLAB_HEIGHT_M)
            for _ in range(_count(density.groups, rng)):
                line, clockwise = walking_line(), bool(rng.random() < 0.5)
                spawner.group(lambda lateral, line=line, cw=clockwise: sidewalk_loop(line + lateral, cw),
                              rng.uniform(0.8, 1.4), float(rng.uniform(0, 400)))
    _camera_path_agents(spawner, density, camera)
    return AgentSet(tuple(spawner.agents))


def _camera_path_agents(spawner: _Spawner, density: AgentDensity, camera: CameraMotion) -> None:
    """The crowd on the camera's own sidewalk: walkers, groups and standing people on the lines
    beside it, people crossing it, and the escort walking along with it."""
    rng, path = spawner.rng, camera.path
    per_100m = path.length / 100.0

    def side_loop(clockwise: bool, lateral: float = 0.0) -> LoopPath:
        line = SIDE_LINES_M[int(rng.integers(2))] + rng.uniform(-0.1, 0.1) + lateral
        return LoopPath(*offset_loop(path, line).as_row()[:5], clockwise=clockwise)

    for _ in range(_count(density.path_walkers * per_100m, rng)):
        spawner.add(AgentKind.PEDESTRIAN, side_loop(bool(rng.random() < 0.5)), rng.uniform(0.8, 1.6),
                    SLAB_HEIGHT_M)
    for _ in range(_count(density.path_standing * per_100m, rng)):
        spawner.add(AgentKind.PEDESTRIAN, side_loop(False), 0.0, SLAB_HEIGHT_M)
    for _ in range(_count(density.path_groups * per_100m, rng)):
        clockwise = bool(rng.random() < 0.5)
        line = SIDE_LINES_M[int(rng.integers(2))]
        spread = 0.35 if line > 0 else 0.4  # the members keep 0.6 m or more from the camera's line

        def member_path(lateral: float, line=line, clockwise=clockwise) -> LoopPath:
            return LoopPath(*offset_loop(path, line + lateral).as_row()[:5], clockwise=clockwise)

        spawner.group(member_path, rng.uniform(0.8, 1.5), float(rng.uniform(0, path.length)), spread)
    for _ in range(_count(density.path_crossers * per_100m, rng)):
        xy, heading = path.evaluate(np.array([rng.uniform(0, path.length)]))
        inward = np.array([-np.sin(heading[0]), np.cos(heading[0])]) * (-1.0 if path.clockwise else 1.0)
        a, b = xy[0] - inward * 1.75, xy[0] + inward * 1.25  # curb side to lot side of the sidewalk
        spawner.add(AgentKind.PEDESTRIAN, ShuttlePath(*a, *b), rng.uniform(0.8, 1.4), SLAB_HEIGHT_M)
    escort = min(int(round(density.escort)), len(ESCORT_PLACES))
    if escort:
        start_xy, heading = camera.path.evaluate(np.array([camera.s0_m]))
        forward = np.array([np.cos(heading[0]), np.sin(heading[0])])
        outward = np.array([forward[1], -forward[0]]) * (-1.0 if path.clockwise else 1.0)
        for lateral, along in ESCORT_PLACES[:escort]:
            member_path = offset_loop(path, lateral)
            s0 = arc_length_near(member_path, start_xy[0] + forward * along + outward * lateral)
            spawner.add(AgentKind.PEDESTRIAN, member_path, camera.profile.speed_mps, SLAB_HEIGHT_M, s0)
