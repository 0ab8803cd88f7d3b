"""Agents: walkers move their limbs, motion masks hold exactly the moving agents, the crowd
fills the view, an escort walks with the camera."""

import numpy as np
import pytest

from semvo.camera import PinholeCamera
from semvo.sim.agents import WALK_CYCLE_M, Agent, AgentKind, AgentSet, car_template, person_template
from semvo.sim.labels import SimClass
from semvo.sim.paths import ShuttlePath
from semvo.sim.render import Renderer
from semvo.sim.simulate import pal_camera

# camera frames: x right, y down, z forward
R_LOOKING_WEST = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
R_LOOKING_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])


def pose(R: np.ndarray, centre) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, centre
    return T


def adult(seed: int):
    """A person template of an adult (the draw makes a child now and then)."""
    rng = np.random.default_rng(seed)
    while True:
        body = person_template(rng)
        if body.mesh.triangles[..., 2].max() > 1.5:
            return body


def walker(x: float, y: float, speed: float, seed: int = 0) -> Agent:
    """A pedestrian at (x, y) at t = 0 walking north at `speed` (0 = standing)."""
    return Agent(AgentKind.PEDESTRIAN, ShuttlePath(x, y, x, y + 500.0), speed, 0.0, 0.0, adult(seed))


def test_a_walker_swings_its_legs_and_a_standing_person_does_not(static_sim):
    """A camera 3 m to the side moves north with the walker: between two frames half a gait cycle
    apart only the limbs move in the image; a standing person seen by a still camera does not
    change at all."""
    x, y, speed = 122.0, 40.0, 1.4  # on the centre line of a road (x = 2 pitches), nothing between
    camera = PinholeCamera(128, 128, 120.0, 120.0, 63.5, 63.5)
    walking = AgentSet((walker(x, y, speed),))
    renderer = Renderer(static_sim.world, camera, static_sim.atlas, walking)
    t0 = 2.0
    t1 = t0 + walking.agents[0].template.cycle_m / (2 * speed)
    frames = [renderer.render(pose(R_LOOKING_WEST, (x + 3.0, y + speed * t, 0.9)), t) for t in (t0, t1)]
    person = [f.labels == SimClass.PERSON for f in frames]
    assert min(p.sum() for p in person) > 300
    changed = person[0] ^ person[1]
    assert changed.sum() > 80
    rows = np.nonzero(changed)[0]
    assert np.median(rows) > 64  # mostly legs: the lower half of the view
    assert np.all(frames[0].moving[person[0]]) and np.all(frames[1].moving[person[1]])

    standing = Renderer(static_sim.world, camera, static_sim.atlas, AgentSet((walker(x, y, 0.0),)))
    still = [standing.render(pose(R_LOOKING_WEST, (x + 3.0, y, 0.9)), t) for t in (t0, t1)]
    assert (still[0].labels == SimClass.PERSON).sum() > 300
    assert np.array_equal(still[0].labels, still[1].labels) and np.array_equal(still[0].image, still[1].image)
    assert not still[0].moving.any()


def test_gait_swing_grows_with_speed_and_stride_with_size():
    from semvo.sim.agents import gait_amplitude

    slow, fast = (gait_amplitude(AgentKind.PEDESTRIAN, v) for v in (0.7, 1.4))
    assert gait_amplitude(AgentKind.PEDESTRIAN, 0.0) == 0.0 and 0 < slow < fast
    assert gait_amplitude(AgentKind.CAR, 5.0) == 0.0
    heights, cycles = [], []
    rng = np.random.default_rng(3)
    for _ in range(60):
        body = person_template(rng)
        heights.append(body.mesh.triangles[..., 2].max())
        cycles.append(body.cycle_m)
    assert min(heights) < 1.35 and max(heights) > 1.8  # children and tall adults
    assert np.corrcoef(heights, cycles)[0, 1] > 0.99 and max(cycles) <= 1.1 * WALK_CYCLE_M


def test_motion_mask_holds_walkers_not_parked_cars_or_standing_people(static_sim):
    """Seen from above: a parked car of the world and a stopped car agent are 0 in the motion
    mask, a standing person is 0, a walking person is 255 (True)."""
    world = static_sim.world
    car = world.mesh.class_ids == SimClass.CAR
    centre = world.mesh.triangles[car][:40].reshape(-1, 3).mean(axis=0)  # one parked car's parts
    x, y = centre[:2]
    stopped_car = Agent(AgentKind.CAR, ShuttlePath(x, y + 5.0, x + 100.0, y + 5.0), 0.0, 0.0, 0.0,
                        car_template(np.random.default_rng(1)))
    agents = AgentSet((walker(x + 3.0, y, 1.3, seed=1), walker(x - 3.0, y, 0.0, seed=2), stopped_car))
    camera = PinholeCamera(160, 160, 110.0, 110.0, 79.5, 79.5)
    frame = Renderer(world, camera, static_sim.atlas, agents).render(pose(R_LOOKING_DOWN, (x, y, 6.0)), 1.0)
    person = frame.labels == SimClass.PERSON
    right = np.zeros_like(person)
    right[:, 80:] = True
    assert (person & right).sum() > 20 and (person & ~right).sum() > 20
    assert np.all(frame.moving[person & right]) and not frame.moving[person & ~right].any()
    cars = frame.labels == SimClass.CAR
    assert cars.sum() > 500 and not frame.moving[cars].any()
    assert np.array_equal(frame.moving, person & right)


@pytest.fixture(scope="module")
def crowd_sim(make_simulation):
    return make_simulation("campus-crowd")


def test_the_crowd_fills_a_tenth_of_the_view(crowd_sim):
    """A short 160x120 render: moving agents cover over 10% of the valid pixels on average and
    4% in every frame (the scenario's targets), more than campus-dynamic."""
    renderer = crowd_sim.renderer(pal_camera(160, 120))
    valid = renderer.camera.valid_mask()
    shares = [crowd_sim.render_frame(renderer, index).moving[valid].mean() for index in (0, 60, 120, 180)]
    assert np.mean(shares) >= 0.10 and min(shares) >= 0.04


def test_the_escort_walks_with_the_camera_at_its_speed(crowd_sim):
    """Some agents stay within 3 m of the camera for 10 s while it walks 10 m: the group walking
    along with it, which geometry alone takes for static structure."""
    times = np.arange(0.0, 10.0, 0.5)
    camera_xy = crowd_sim.motion.T_world_cam(times)[:, :2, 3]
    distances = np.stack([np.linalg.norm(crowd_sim.agents.positions(t) - xy, axis=1)
                          for t, xy in zip(times, camera_xy, strict=True)])
    escorts = np.all(distances < 3.0, axis=0)
    assert escorts.sum() >= 3
    speeds = {a.speed_mps for a, kept in zip(crowd_sim.agents.agents, escorts, strict=True) if kept}
    assert speeds == {crowd_sim.scenario.motion.speed_mps}


def test_crowd_frames_with_motion_blur_are_deterministic(make_simulation):
    camera = pal_camera(160, 120)
    a, b = (make_simulation("campus-crowd", 4, noise_std=4.0) for _ in range(2))
    first, second = (sim.render_frame(sim.renderer(camera), 30) for sim in (a, b))
    assert np.array_equal(first.image, second.image) and np.array_equal(first.moving, second.moving)
    assert first.moving.any()


def test_agent_meshes_do_not_depend_on_the_calls_before(dynamic_sim):
    agents = dynamic_sim.agents
    near = dynamic_sim.motion.T_world_cam(0.0)[:2, 3]
    # the same selection again (at the same and at a later time), a smaller one, all agents, the first
    calls = [(0.0, near, 30.0), (0.0, near, 30.0), (0.02, near, 30.0), (0.2, near, 8.0), (0.3, None, np.inf),
             (0.4, near, 30.0)]
    sizes = set()
    for t, near_xy, radius in calls:
        kept = agents.mesh_at(t, near_xy, radius)
        fresh = AgentSet(agents.agents).mesh_at(t, near_xy, radius)  # a new set: nothing kept from before
        sizes.add(len(kept.mesh))
        for field in ("triangles", "uv_m", "normals", "class_ids", "texture_ids", "tints"):
            assert np.array_equal(getattr(kept.mesh, field), getattr(fresh.mesh, field)), field
        assert np.array_equal(kept.moving, fresh.moving)
        assert np.array_equal(kept.velocity_mps, fresh.velocity_mps)
    assert len(sizes) >= 3
