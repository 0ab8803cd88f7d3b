"""Paths and camera motion: smooth, at the profile's speed and height, axis up."""

from dataclasses import replace

import numpy as np
import pytest

from semvo.errors import SemvoError
from semvo.sim.labels import SimClass
from semvo.sim.meshes import Mesh, MeshBuilder
from semvo.sim.motion import CameraMotion, MotionProfile, path_obstructions
from semvo.sim.paths import LoopPath, ShuttlePath
from semvo.sim.scenarios import BENCHMARK_SUITE, SCENARIOS, get_scenario
from semvo.sim.textures import Texture
from semvo.sim.world import generate_world


def test_loop_path_is_continuous_and_its_heading_is_the_tangent():
    path = LoopPath(0.0, 0.0, 40.0, 20.0, 3.0)
    s = np.linspace(-5, path.length + 5, 5001)
    xy, heading = path.evaluate(s)
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    assert np.allclose(step, s[1] - s[0], rtol=1e-3, atol=1e-6)
    tangent = np.diff(xy, axis=0)
    expected = np.arctan2(tangent[:, 1], tangent[:, 0])
    assert np.allclose(np.angle(np.exp(1j * (heading[:-1] - expected))), 0.0, atol=0.02)
    assert path.length == pytest.approx(2 * 34 + 2 * 14 + 2 * np.pi * 3)
    cw = LoopPath(0.0, 0.0, 40.0, 20.0, 3.0, clockwise=True)
    assert np.allclose(cw.evaluate(np.array([1.0]))[0], path.evaluate(np.array([-1.0]))[0])


def test_shuttle_path_goes_back_and_forth():
    path = ShuttlePath(0.0, 0.0, 10.0, 0.0)
    xy, heading = path.evaluate(np.array([2.0, 12.0, 22.0]))
    assert np.allclose(xy[:, 0], [2.0, 8.0, 2.0])
    assert np.allclose(np.cos(heading), [1.0, -1.0, 1.0])


def test_robot_motion_speed_height_and_axis(static_sim):
    motion = static_sim.motion
    t = np.arange(0, 60, 0.1)
    T = motion.T_world_cam(t)
    speeds = np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1) / 0.1
    assert np.allclose(speeds, 1.0, atol=0.05)
    assert np.allclose(T[:, 2, 3], 0.12 + 0.65, atol=0.02)
    tilt = np.degrees(np.arccos(T[:, 2, 2]))
    assert tilt.max() < 3.0
    assert np.allclose(T[:, :3, :3] @ T[:, :3, :3].transpose(0, 2, 1), np.eye(3), atol=1e-9)


def test_rapid_motion_turns_fast(static_sim):
    motion = CameraMotion(static_sim.world, get_scenario("rapid-motion").motion, 1)
    T = motion.T_world_cam(np.arange(0, 20, 0.1))
    yaw = np.unwrap(np.arctan2(T[:, 1, 0], T[:, 0, 0]))
    assert np.abs(np.diff(yaw)).max() / 0.1 > np.radians(60)


def test_vehicle_motion_drives_on_the_road(static_sim):
    motion = CameraMotion(static_sim.world, MotionProfile(on_road=True, height_m=1.8, speed_mps=7.0,
                                                          corner_radius_m=7.0), 1)
    T = motion.T_world_cam(np.arange(0, 30, 0.1))
    assert np.allclose(T[:, 2, 3], 1.8, atol=0.05)


def test_scenarios_and_benchmark_suite():
    names = {s.name for s in SCENARIOS}
    assert {"campus-static", "campus-dynamic", "street-vehicle", "rapid-motion"} <= names
    assert len(BENCHMARK_SUITE) >= 6
    for name, seed in BENCHMARK_SUITE:
        scenario = get_scenario(name)
        assert isinstance(seed, int)
        assert scenario.motion.speed_mps * scenario.frames / scenario.rate_hz >= 50.0
    with pytest.raises(SemvoError, match="unknown scenario"):
        get_scenario("moon-base")


@pytest.mark.parametrize("scenario", ["campus-dynamic", "street-vehicle"])
def test_no_camera_path_passes_through_the_world(scenario):
    """Seed 63's robot once walked through a wall: a lot's gap wall ran past the lot's end across
    the sidewalk (now clipped to the lot). Full-size worlds; seed 63 and the benchmark seeds."""
    spec = get_scenario(scenario)
    for seed in (1, 2, 63):
        simulation_world = generate_world(spec.world, seed)
        motion = CameraMotion(simulation_world, spec.motion, seed)
        positions = motion.T_world_cam(np.arange(600) / spec.rate_hz)[:, :3, 3]
        assert len(path_obstructions(simulation_world, positions)) == 0, (scenario, seed)


def test_path_obstructions_finds_a_wall_across_the_path(static_sim):
    motion = static_sim.motion
    positions = motion.T_world_cam(np.arange(0, 20, 0.1))[:, :3, 3]
    assert len(path_obstructions(static_sim.world, positions)) == 0
    wall = MeshBuilder()
    x, y, _ = positions[50]
    heading = np.arctan2(*(positions[51, 1::-1] - positions[50, 1::-1]))
    wall.add_box((x, y, 0.12), (0.3, 3.0, 2.0), heading, SimClass.WALL, Texture.PLASTER)  # across the path
    blocked_world = replace(static_sim.world, mesh=Mesh.concatenate([static_sim.world.mesh, wall.build()]))
    blocked = path_obstructions(blocked_world, positions)
    assert blocked.min() >= 45 and blocked.max() <= 55 and 50 in blocked  # 0.45 m either side at 1 m/s
