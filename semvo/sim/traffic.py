"""Spawning the moving agents of a world: pedestrians on sidewalks and crosswalks, cyclists near
the curb, cars in the lanes. Deterministic from the seed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semvo.sim.agents import TEMPLATES, Agent, AgentKind, AgentSet
from semvo.sim.paths import LoopPath, ShuttlePath
from semvo.sim.world import SLAB_HEIGHT_M, World

PEDESTRIAN_INSETS_M = (1.0, 3.25)  # walking lines, metres from the curb (the robot walks 2.15)


@dataclass(frozen=True)
class AgentDensity:
    """How many agents of each kind, per block of the world."""

    pedestrians: float = 0.0
    """pedestrians walking around a block on its sidewalk"""
    crossing: float = 0.0
    """pedestrians walking to and fro over a crosswalk"""
    cyclists: float = 0.0
    """cyclists riding around a block near the curb"""
    cars: float = 0.0
    """cars driving around one or more blocks in the lanes"""

    def scaled(self, factor: float) -> AgentDensity:
        """Every rate times `factor` (>= 0; 0 = no agents at all)."""
        if not (np.isfinite(factor) and factor >= 0):
            raise ValueError(f"agent density factor must be finite and >= 0, got {factor}")
        return AgentDensity(*(rate * factor for rate in
                              (self.pedestrians, self.crossing, self.cyclists, self.cars)))


def _count(rate: float, rng: np.random.Generator) -> int:
    return int(rng.poisson(rate)) if rate > 0 else 0


def spawn_agents(world: World, density: AgentDensity, seed: int) -> AgentSet:
    """Agents for every block of `world` at `density`, deterministic from `seed`."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 2]))
    p = world.params
    w = p.road_width_m / 2
    agents: list[Agent] = []

    def add(kind: AgentKind, path, speed: float, base: float) -> None:
        s0 = float(rng.uniform(0, path.length))
        agents.append(Agent(kind, path, speed, s0, base, TEMPLATES[kind](rng)))

    for i in range(p.blocks_x):
        for j in range(p.blocks_y):
            x0, y0, x1, y1 = world.block_slab(i, j)
            for _ in range(_count(density.pedestrians, rng)):
                inset = PEDESTRIAN_INSETS_M[int(rng.integers(2))] + rng.uniform(-0.15, 0.15)
                path = LoopPath(x0 + inset, y0 + inset, x1 - inset, y1 - inset, 1.0, bool(rng.random() < 0.5))
                add(AgentKind.PEDESTRIAN, path, rng.uniform(0.9, 1.6), SLAB_HEIGHT_M)
            for _ in range(_count(density.cyclists, rng)):
                path = LoopPath(x0 - 2.6, y0 - 2.6, x1 + 2.6, y1 + 2.6, 4.0, False)
                add(AgentKind.CYCLIST, path, rng.uniform(3.0, 6.0), 0.0)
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
                add(AgentKind.PEDESTRIAN, path, rng.uniform(0.9, 1.4), 0.0)
            for _ in range(_count(density.cars, rng)):
                i1 = min(i + int(rng.integers(0, 2)), p.blocks_x - 1)
                j1 = min(j + int(rng.integers(0, 2)), p.blocks_y - 1)
                gx0, gy0, gx1, gy1 = world.group_slab(i, j, i1, j1)
                clockwise = bool(rng.random() < 0.5)
                lane = (w - 2.0) if clockwise else (w + 2.0)  # right-hand traffic
                path = LoopPath(gx0 - lane, gy0 - lane, gx1 + lane, gy1 + lane, 6.0, clockwise)
                add(AgentKind.CAR, path, rng.uniform(4.0, 9.0), 0.0)
    return AgentSet(tuple(agents))
