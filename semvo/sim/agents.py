"""Moving agents (pedestrians, cyclists, cars): articulated box meshes moving along paths.

An agent's pose is a pure function of time: arc length s(t) = s0 + speed * t along its path.
Template meshes are in the agent's own frame (x forward, y left, z up, origin on the ground).
Limbs swing about a horizontal axis across the body (local y) through their joint, by
swing * amplitude * sin(2 pi s / cycle + phase): a walker's legs and arms (amplitude growing with
speed, none when standing), a cyclist's legs as it pedals.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from functools import cached_property

import numpy as np

from semvo.sim.labels import SimClass as C
from semvo.sim.meshes import Mesh, box_meshes
from semvo.sim.paths import LoopPath, ShuttlePath, evaluate_loops, evaluate_shuttles
from semvo.sim.textures import Texture as T

CAR_COLOURS = ((0.85, 0.1, 0.1), (0.1, 0.2, 0.7), (0.9, 0.9, 0.9), (0.15, 0.15, 0.15), (0.6, 0.6, 0.62),
               (0.2, 0.45, 0.2), (0.9, 0.75, 0.2), (0.35, 0.2, 0.1))
SHIRT_TEXTURES = (T.CLOTH, T.CLOTH, T.STRIPES, T.CHECKS)
TROUSER_TEXTURES = (T.CLOTH, T.DENIM, T.DENIM)
SKIN_TONES = ((1.0, 1.0, 1.0), (0.85, 0.78, 0.72), (0.62, 0.5, 0.42), (0.42, 0.32, 0.26))
WALK_CYCLE_M = 1.4  # distance of one full gait cycle (two steps) of an adult
WALK_AMPLITUDE_RAD = 0.42  # hip swing at 1.4 m/s
PEDAL_CYCLE_M = 4.5  # distance per crank turn
PEDAL_AMPLITUDE_RAD = 0.45


class AgentKind(StrEnum):
    PEDESTRIAN = "pedestrian"
    CYCLIST = "cyclist"
    CAR = "car"


@dataclass(frozen=True)
class Body:
    """An agent's template: its mesh and how each triangle's limb swings.

    Attributes:
        mesh: N triangles in the agent frame.
        swing: [N] float32, the limb's share of the gait amplitude, signed (0 = rigid).
        pivot_xz: [N, 2] float32, the joint (x, z) in the agent frame that the limb turns about, m.
        detail: [N] bool, small parts (lights, plates, hands, hair...) left out beyond
            DETAIL_RADIUS_M, where they are a few pixels or less.
        cycle_m: distance of one full gait cycle, m.
    """

    mesh: Mesh
    swing: np.ndarray
    pivot_xz: np.ndarray
    detail: np.ndarray
    cycle_m: float = 1.0

    def __len__(self) -> int:
        return len(self.mesh)


class BodyBuilder:
    """Boxes of an agent template, each rigid or a limb (swing, joint); `build()` -> Body."""

    def __init__(self):
        self._boxes: list[tuple] = []

    def add_box(self, base_centre, size, class_id: int, texture: T, tint=(1.0, 1.0, 1.0), swing: float = 0.0,
                joint_xz=(0.0, 0.0), detail: bool = False) -> None:
        """An axis-aligned box on `base_centre` (its bottom face centre) of `size` (m), that
        swings by `swing` about `joint_xz`; a `detail` is left out far away (Body.detail)."""
        self._boxes.append((base_centre, size, class_id, int(texture), tint, swing, joint_xz, detail))

    def build(self, cycle_m: float = 1.0) -> Body:
        centres, sizes, classes, textures, tints, swing, joints, detail = zip(*self._boxes, strict=True)
        mesh = box_meshes(centres, sizes, classes, textures, np.asarray(tints, np.float64))
        return Body(mesh, np.repeat(np.asarray(swing, np.float32), 12),
                    np.repeat(np.asarray(joints, np.float32), 12, axis=0),
                    np.repeat(np.asarray(detail, bool), 12), cycle_m)


def car_template(rng: np.random.Generator) -> Body:
    """A car, about 4.3 x 1.8 x 1.5 m: painted body with door seams, glass cabin between pillars
    under a roof, head and tail lights, number plates, bumpers, grille, mirrors, wheels with rims;
    random paint colour."""
    b = BodyBuilder()
    paint = np.asarray(CAR_COLOURS[rng.integers(len(CAR_COLOURS))]) * rng.uniform(0.85, 1.1)
    length, width = rng.uniform(3.9, 4.7), 1.78
    half = length / 2
    b.add_box((0, 0, 0.3), (length, width, 0.68), C.CAR, T.CAR_PAINT, paint)
    cabin_x, cabin_l = -0.15, length * 0.52
    b.add_box((cabin_x, 0, 0.98), (cabin_l, width - 0.16, 0.48), C.CAR, T.GLASS)
    b.add_box((cabin_x, 0, 1.46), (cabin_l + 0.04, width - 0.12, 0.05), C.CAR, T.CAR_PAINT, paint)
    for x in (cabin_x - cabin_l / 2, cabin_x, cabin_x + cabin_l / 2):  # C, B and A pillars
        for y in (-(width - 0.16) / 2, (width - 0.16) / 2):
            b.add_box((x, y, 0.98), (0.09, 0.04, 0.48), C.CAR, T.CAR_PAINT, paint, detail=True)
    for x, face in ((half, 1.0), (-half, -1.0)):
        b.add_box((x, 0, 0.25), (0.12, width + 0.02, 0.22), C.CAR, T.RUBBER, detail=True)  # bumper
        b.add_box((x + face * 0.015, 0, 0.36), (0.03, 0.52, 0.12), C.CAR, T.PLATE, detail=True)
        light = T.CAR_LIGHT if face > 0 else T.TAIL_LIGHT
        for y in (-(width / 2 - 0.25), width / 2 - 0.25):
            b.add_box((x + face * 0.01, y, 0.72), (0.03, 0.34, 0.16), C.CAR, light, detail=True)
    b.add_box((half + 0.01, 0, 0.66), (0.03, 0.62, 0.18), C.CAR, T.RUBBER, detail=True)  # grille
    b.add_box((0, 0, 0.5), (length - 0.3, width + 0.02, 0.07), C.CAR, T.RUBBER, detail=True)  # side trim
    b.add_box((cabin_x, 0, 0.96), (cabin_l, width - 0.14, 0.03), C.CAR, T.METAL, (1.3, 1.3, 1.3),
              detail=True)  # window sills
    for x in (-0.32 * length, 0.32 * length):  # wheel arches
        b.add_box((x, 0, 0.6), (0.82, width + 0.01, 0.07), C.CAR, T.RUBBER, detail=True)
    for x in (half - 0.12, -half + 0.12):  # side indicators
        b.add_box((x, 0, 0.66), (0.1, width + 0.015, 0.05), C.CAR, T.TAIL_LIGHT, (1.1, 0.8, 0.3), detail=True)
    if rng.random() < 0.4:
        for y in (-0.6, 0.6):
            b.add_box((cabin_x, y, 1.51), (cabin_l * 0.8, 0.05, 0.05), C.CAR, T.METAL,
                      detail=True)  # roof rails
    for y in (-(width / 2 + 0.06), width / 2 + 0.06):
        b.add_box((cabin_x + cabin_l / 2 - 0.1, y, 1.0), (0.12, 0.12, 0.1), C.CAR, T.CAR_PAINT, paint,
                  detail=True)  # mirrors
    for x in (-0.32 * length, 0.32 * length):
        for y in (-0.8, 0.8):
            b.add_box((x, y, 0.0), (0.64, 0.22, 0.64), C.CAR, T.RUBBER)
            b.add_box((x, np.sign(y) * 0.915, 0.14), (0.38, 0.01, 0.38), C.CAR, T.RIM, detail=True)
    return b.build()


def person_template(rng: np.random.Generator) -> Body:
    """An articulated pedestrian: shoes, legs, hips, torso, arms, hands, neck, head and hair,
    sometimes a backpack; adults 1.55-1.9 m tall, children 1.0-1.3 m, build and clothes varied."""
    b = BodyBuilder()
    s = rng.uniform(0.58, 0.75) if rng.random() < 0.12 else rng.uniform(0.9, 1.08)
    w = s * rng.uniform(0.88, 1.15)  # girth
    shirt = rng.uniform(0.15, 1.0, 3)
    trousers = rng.uniform(0.1, 0.6) * np.array([1, 1, rng.uniform(1.0, 1.6)])
    shirt_texture = SHIRT_TEXTURES[rng.integers(len(SHIRT_TEXTURES))]
    trouser_texture = TROUSER_TEXTURES[rng.integers(len(TROUSER_TEXTURES))]
    skin = SKIN_TONES[rng.integers(len(SKIN_TONES))]
    hip, shoulder = 0.86 * s, 1.42 * s
    for side in (1.0, -1.0):  # left (+y) leg forward when the left arm is back
        y_leg, y_arm = side * 0.085 * w, side * (0.19 + 0.055) * w
        b.add_box((0.03 * s, y_leg, 0.0), (0.26 * s, 0.11 * w, 0.08 * s), C.PERSON, T.RUBBER,
                  swing=side, joint_xz=(0.0, hip), detail=True)
        b.add_box((0.0, y_leg, 0.07 * s), (0.15 * s, 0.13 * w, hip - 0.07 * s), C.PERSON, trouser_texture,
                  trousers, swing=side, joint_xz=(0.0, hip))
        b.add_box((0.0, y_arm, shoulder - 0.58 * s), (0.09 * w, 0.09 * w, 0.58 * s), C.PERSON, shirt_texture,
                  shirt, swing=-0.8 * side, joint_xz=(0.0, shoulder))
        b.add_box((0.0, y_arm, shoulder - 0.68 * s), (0.08 * w, 0.07 * w, 0.1 * s), C.PERSON, T.SKIN, skin,
                  swing=-0.8 * side, joint_xz=(0.0, shoulder), detail=True)
    b.add_box((0, 0, hip - 0.06 * s), (0.2 * w, 0.34 * w, 0.14 * s), C.PERSON, trouser_texture, trousers)
    b.add_box((0, 0, hip + 0.06 * s), (0.22 * w, 0.38 * w, 0.52 * s), C.PERSON, shirt_texture, shirt)
    b.add_box((0, 0, hip + 0.04 * s), (0.23 * w, 0.39 * w, 0.04 * s), C.PERSON, T.RUBBER, detail=True)  # belt
    b.add_box((0, 0, 1.41 * s), (0.17 * w, 0.22 * w, 0.04 * s), C.PERSON, T.CLOTH, shirt * 0.6,
              detail=True)  # collar
    if rng.random() < 0.4:  # a print on the shirt
        b.add_box((0.11 * w, 0, 1.1 * s), (0.012, 0.18 * w, 0.14 * s), C.PERSON, T.CLOTH,
                  rng.uniform(0.1, 1.0, 3), detail=True)
    b.add_box((0, 0, 1.44 * s), (0.1 * s, 0.1 * s, 0.07 * s), C.PERSON, T.SKIN, skin, detail=True)
    b.add_box((0.01 * s, 0, 1.5 * s), (0.19 * s, 0.16 * s, 0.22 * s), C.PERSON, T.SKIN, skin)
    b.add_box((-0.02 * s, 0, 1.6 * s), (0.18 * s, 0.17 * s, 0.13 * s), C.PERSON, T.HAIR,
              rng.uniform(0.4, 1.6, 3) ** 0.5, detail=True)
    if rng.random() < 0.3:
        b.add_box((-0.16 * w, 0, 1.0 * s), (0.12 * w, 0.3 * w, 0.38 * s), C.PERSON, T.CLOTH,
                  rng.uniform(0.1, 0.9, 3), detail=True)
    return b.build(WALK_CYCLE_M * s)


def cyclist_template(rng: np.random.Generator) -> Body:
    """A bicycle (class bicycle) with its rider (class rider), whose legs pedal."""
    b = BodyBuilder()
    for x in (-0.52, 0.52):
        b.add_box((x, 0, 0.0), (0.66, 0.05, 0.66), C.BICYCLE, T.RIM)
    b.add_box((0, 0, 0.5), (1.0, 0.05, 0.08), C.BICYCLE, T.METAL, rng.uniform(0.3, 1.2, 3))
    b.add_box((-0.15, 0, 0.5), (0.06, 0.05, 0.45), C.BICYCLE, T.METAL)
    b.add_box((0.45, 0, 0.55), (0.05, 0.5, 0.5), C.BICYCLE, T.METAL)
    shirt = rng.uniform(0.2, 1.0, 3)
    hip = 0.95
    for side in (1.0, -1.0):
        b.add_box((0.0, side * 0.1, 0.25), (0.13, 0.12, hip - 0.25), C.RIDER, T.DENIM, (0.6, 0.6, 0.7),
                  swing=side, joint_xz=(-0.1, hip))
        b.add_box((0.25, side * 0.24, 0.95), (0.45, 0.08, 0.08), C.RIDER, T.CLOTH, shirt, detail=True)
    b.add_box((-0.1, 0, 0.9), (0.3, 0.32, 0.15), C.RIDER, T.DENIM, (0.6, 0.6, 0.7))
    b.add_box((0.0, 0, 1.05), (0.36, 0.4, 0.5), C.RIDER, T.STRIPES, shirt)
    b.add_box((0.1, 0, 1.58), (0.2, 0.17, 0.22), C.RIDER, T.SKIN, SKIN_TONES[rng.integers(len(SKIN_TONES))])
    b.add_box((0.08, 0, 1.7), (0.26, 0.22, 0.1), C.RIDER, T.CLOTH, rng.uniform(0.2, 1.0, 3), detail=True)
    return b.build(PEDAL_CYCLE_M)


TEMPLATES = {AgentKind.PEDESTRIAN: person_template, AgentKind.CYCLIST: cyclist_template,
             AgentKind.CAR: car_template}
# an agent whose centre comes closer than this to the camera is left out (it would engulf it)
CLEARANCE_M = {AgentKind.PEDESTRIAN: 0.45, AgentKind.CYCLIST: 0.9, AgentKind.CAR: 2.6}
# beyond these distances a car's plates and lights, a person's hands, belt and hair are a few
# pixels at 1280x960 or less: left out
DETAIL_RADIUS_M = {AgentKind.PEDESTRIAN: 10.0, AgentKind.CYCLIST: 10.0, AgentKind.CAR: 20.0}


def gait_amplitude(kind: AgentKind, speed_mps: float) -> float:
    """Limb swing amplitude (rad) of an agent of `kind` at `speed_mps`: walkers swing more the
    faster they walk (none when standing), riders pedal at a constant amplitude, cars have none."""
    if kind is AgentKind.PEDESTRIAN:
        return WALK_AMPLITUDE_RAD * float(np.clip(speed_mps / 1.4, 0.0, 1.3))
    if kind is AgentKind.CYCLIST:
        return PEDAL_AMPLITUDE_RAD if speed_mps > 0 else 0.0
    return 0.0


@dataclass(frozen=True)
class Agent:
    """One agent: `template` moved along `path` at `speed_mps` from arc length `s0_m`;
    `base_height_m` lifts it onto the sidewalk. Speed 0 = standing still (never moving).
    Its limbs swing with phase 2 pi s / template.cycle_m + `gait_phase_rad`."""

    kind: AgentKind
    path: LoopPath | ShuttlePath
    speed_mps: float
    s0_m: float
    base_height_m: float
    template: Body
    gait_phase_rad: float = 0.0

    @property
    def moving(self) -> bool:
        return self.speed_mps > 0

    def pose(self, t: float) -> tuple[np.ndarray, float]:
        """(x, y) position [2] and heading (rad) at time `t` (s)."""
        xy, heading = self.path.evaluate(np.array([self.s0_m + self.speed_mps * t]))
        return xy[0], float(heading[0])


@dataclass(frozen=True)
class AgentMesh:
    """The agents' triangles in the world at one time: `mesh` and, per triangle, whether its
    agent moves (`moving` [N] bool) and its agent's velocity (`velocity_mps` [N, 3] float32,
    world frame, m/s; limbs' own swing left out)."""

    mesh: Mesh
    moving: np.ndarray
    velocity_mps: np.ndarray


@dataclass(frozen=True)
class AgentSet:
    """All agents of a scenario; poses and meshes are computed for all agents at once."""

    agents: tuple[Agent, ...]

    @property
    def triangle_capacity(self) -> int:
        """The most triangles `mesh_at` can return: every agent's whole template."""
        return sum(len(a.template) for a in self.agents)

    @cached_property
    def _arrays(self) -> dict:
        """Per-agent path parameters and the agents' templates stacked, with owners."""
        loops = [a for a in self.agents if isinstance(a.path, LoopPath)]
        order = loops + [a for a in self.agents if not isinstance(a.path, LoopPath)]
        shuttles = order[len(loops):]
        templates = Mesh.concatenate([a.template.mesh for a in order])
        owner = np.repeat(np.arange(len(order)), [len(a.template) for a in order])
        empty = np.zeros(0, np.float32)
        return {
            "order": order,
            "loops": np.array([a.path.as_row() for a in loops]).reshape(-1, 6),
            "shuttles": np.array([[a.path.ax, a.path.ay, a.path.bx, a.path.by]
                                  for a in shuttles]).reshape(-1, 4),
            "s0": np.array([a.s0_m for a in order]), "speed": np.array([a.speed_mps for a in order]),
            "base": np.array([a.base_height_m for a in order], np.float32),
            "clearance": np.array([CLEARANCE_M[a.kind] for a in order]),
            "detail_radius": np.array([DETAIL_RADIUS_M[a.kind] for a in order]),
            "moving": np.array([a.moving for a in order], bool),
            "amplitude": np.array([gait_amplitude(a.kind, a.speed_mps) for a in order]),
            "cycle": np.array([a.template.cycle_m for a in order]),
            "phase": np.array([a.gait_phase_rad for a in order]),
            "swing": np.concatenate([a.template.swing for a in order] or [empty]),
            # beyond the detail radius a person keeps only its parts' sides: the caps (tops and
            # bottoms of legs, arms, torso) are a pixel or less there
            "far_hidden": np.concatenate([_far_hidden(a) for a in order] or [np.zeros(0, bool)]),
            "pivot": np.concatenate([a.template.pivot_xz for a in order] or [empty.reshape(0, 2)]),
            "templates": templates, "owner": owner,
            "sphere_centres": np.array([_bounding_sphere(a.template.mesh)[0] for a in order]).reshape(-1, 3),
            "sphere_radii": np.array([_bounding_sphere(a.template.mesh)[1] for a in order]),
        }

    def _poses(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions [A, 2], headings [A] and arc lengths [A] of the agents in `_arrays` order."""
        arrays = self._arrays
        s = arrays["s0"] + arrays["speed"] * t
        n_loops = len(arrays["loops"])
        xy_loop, heading_loop = evaluate_loops(arrays["loops"], s[:n_loops])
        xy_shuttle, heading_shuttle = evaluate_shuttles(arrays["shuttles"], s[n_loops:])
        return np.concatenate([xy_loop, xy_shuttle]), np.concatenate([heading_loop, heading_shuttle]), s

    def positions(self, t: float) -> np.ndarray:
        """[A, 2] positions at time t, in the order of `agents`."""
        if not self.agents:
            return np.zeros((0, 2))
        xy, _, _ = self._poses(t)
        index = {id(a): i for i, a in enumerate(self._arrays["order"])}
        return xy[[index[id(a)] for a in self.agents]]

    def _kept(self, t: float, near_xy, radius_m: float):
        """Positions [A, 2], headings [A], arc lengths [A], which agents are rendered [A] and
        which of those with their details [A]."""
        xy, heading, s = self._poses(t)
        keep = np.ones(len(xy), bool)
        detailed = keep
        if near_xy is not None:
            distance = np.hypot(*(xy - np.asarray(near_xy, np.float64)[None, :]).T)
            keep = (distance <= radius_m) & (distance >= self._arrays["clearance"])
            detailed = distance <= self._arrays["detail_radius"]
        return xy, heading, s, keep, detailed

    def bounding_spheres_at(self, t: float, near_xy=None, radius_m: float = np.inf):
        """Centres [K, 3] and radii [K] (world, metres) of spheres holding each agent that
        `mesh_at` (same arguments) renders (limbs turn about joints inside the sphere)."""
        if not self.agents:
            return np.zeros((0, 3)), np.zeros(0)
        arrays = self._arrays
        xy, heading, _, keep, _ = self._kept(t, near_xy, radius_m)
        local = arrays["sphere_centres"][keep]
        c, s = np.cos(heading[keep]), np.sin(heading[keep])
        centres = np.stack([c * local[:, 0] - s * local[:, 1] + xy[keep, 0],
                            s * local[:, 0] + c * local[:, 1] + xy[keep, 1],
                            local[:, 2] + arrays["base"][keep]], axis=1)
        return centres, arrays["sphere_radii"][keep]

    def mesh_at(self, t: float, near_xy=None, radius_m: float = np.inf) -> AgentMesh:
        """The agents' triangles in the world at time t, limbs posed; with `near_xy` (the camera),
        only agents within `radius_m` of it and not so close that they would engulf it
        (CLEARANCE_M), their details (and people's part caps) only within DETAIL_RADIUS_M."""
        if not self.agents:
            return AgentMesh(Mesh.concatenate([]), np.zeros(0, bool), np.zeros((0, 3), np.float32))
        arrays = self._arrays
        xy, heading, arc, keep, detailed = self._kept(t, near_xy, radius_m)
        selected = keep[arrays["owner"]] & (detailed[arrays["owner"]] | ~arrays["far_hidden"])
        part = self._template_part(selected)
        owner, tm = part["owner"], part["mesh"]
        local, n = _pose_limbs(tm.triangles, tm.normals, part["swing"], part["pivot"],
                               (arrays["amplitude"] * np.sin(2 * np.pi * arc / arrays["cycle"]
                                                             + arrays["phase"]))[owner])
        c = np.cos(heading).astype(np.float32)[owner]
        s = np.sin(heading).astype(np.float32)[owner]
        world = np.empty_like(local)
        world[..., 0] = c[:, None] * local[..., 0] - s[:, None] * local[..., 1] + xy[owner, 0, None]
        world[..., 1] = s[:, None] * local[..., 0] + c[:, None] * local[..., 1] + xy[owner, 1, None]
        world[..., 2] = local[..., 2] + arrays["base"][owner, None]
        normals = np.stack([c * n[:, 0] - s * n[:, 1], s * n[:, 0] + c * n[:, 1], n[:, 2]], axis=1)
        mesh = Mesh(world, tm.uv_m, normals.astype(np.float32), tm.class_ids, tm.texture_ids, tm.tints)
        speed = arrays["speed"][owner].astype(np.float32)
        velocity = np.stack([speed * c, speed * s, np.zeros_like(speed)], axis=1)
        return AgentMesh(mesh, part["moving"], velocity)

    @cached_property
    def _last_part(self) -> dict:
        """The template triangles of the previous `mesh_at` call (see `_template_part`)."""
        return {}

    def _template_part(self, selected: np.ndarray) -> dict:
        """The template triangles `selected` [N] bool: "mesh" (agent frame, unposed), their
        "owner" agents, limb "swing" and "pivot", and whether their agent is "moving". Frame
        after frame the same agents are near the camera: the last selection is kept and
        reused while it does not change (its arrays are shared, not to be written to)."""
        last = self._last_part
        if "selected" in last and np.array_equal(last["selected"], selected):
            return last
        arrays = self._arrays
        owner = arrays["owner"][selected]
        last.clear()
        last.update(selected=selected, mesh=arrays["templates"].subset(selected), owner=owner,
                    swing=arrays["swing"][selected], pivot=arrays["pivot"][selected],
                    moving=arrays["moving"][owner])
        return last


def _far_hidden(agent: Agent) -> np.ndarray:
    """[N] bool, the template triangles left out beyond the detail radius: the details, and for
    people and riders the caps of their parts (tops and bottoms, a pixel or less there)."""
    body = agent.template
    if agent.kind is AgentKind.CAR:
        return body.detail
    return body.detail | (np.abs(body.mesh.normals[:, 2]) > 0.5)


def _pose_limbs(triangles: np.ndarray, normals: np.ndarray, swing: np.ndarray, pivot_xz: np.ndarray,
                gait: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangles [N, 3, 3] and normals [N, 3] (agent frame) with each limb turned about the
    lateral axis through its joint `pivot_xz` [N, 2] by swing [N] * gait [N] rad (positive
    moves the far end of a hanging limb forward)."""
    angle = (swing * gait).astype(np.float32)
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    dx = triangles[..., 0] - pivot_xz[:, None, 0]
    dz = triangles[..., 2] - pivot_xz[:, None, 1]
    posed = triangles.copy()
    posed[..., 0] = pivot_xz[:, None, 0] + c * dx - s * dz
    posed[..., 2] = pivot_xz[:, None, 1] + s * dx + c * dz
    turned = normals.copy()
    turned[:, 0] = c[:, 0] * normals[:, 0] - s[:, 0] * normals[:, 2]
    turned[:, 2] = s[:, 0] * normals[:, 0] + c[:, 0] * normals[:, 2]
    return posed, turned


def _bounding_sphere(mesh: Mesh) -> tuple[np.ndarray, float]:
    """(centre [3], radius) of a sphere around a template: its box centre, farthest vertex."""
    vertices = mesh.triangles.reshape(-1, 3).astype(np.float64)
    centre = (vertices.min(axis=0) + vertices.max(axis=0)) / 2
    return centre, float(np.linalg.norm(vertices - centre, axis=1).max())
