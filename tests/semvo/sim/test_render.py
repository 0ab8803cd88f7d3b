"""Labels align with the image, agents move, output is deterministic from the seed."""

import cv2
import numpy as np

from semvo.classes import ClassTable
from semvo.sim.labels import SimClass
from semvo.sim.simulate import pal_camera


def test_sim_class_ids_match_the_class_table():
    table = {c.name: c.id for c in ClassTable.load().classes}
    assert {c.name.lower(): int(c) for c in SimClass} == table


def test_sky_labels_are_where_the_image_is_sky_blue(static_sim):
    camera = pal_camera(320, 240)
    frame = static_sim.renderer(camera).render(static_sim.motion.T_world_cam(3.0), 3.0)
    image = frame.image.astype(float)
    sky = frame.labels == SimClass.SKY
    ground = np.isin(frame.labels, [SimClass.ROAD, SimClass.SIDEWALK, SimClass.TERRAIN])
    assert sky.sum() > 500 and ground.sum() > 500
    blueness = image[:, :, 2] - image[:, :, 0]
    assert np.median(blueness[sky]) > 20
    assert np.median(blueness[sky]) > np.median(blueness[ground]) + 20
    assert np.all(frame.labels[~camera.valid_mask()] == 255)
    assert np.all(frame.image[~camera.valid_mask()] == 0)


def test_label_boundaries_coincide_with_image_edges(static_sim):
    camera = pal_camera(640, 480)
    frame = static_sim.renderer(camera).render(static_sim.motion.T_world_cam(5.0), 5.0)
    grey = cv2.cvtColor(frame.image, cv2.COLOR_RGB2GRAY).astype(np.float32)
    magnitude = np.hypot(cv2.Sobel(grey, cv2.CV_32F, 1, 0), cv2.Sobel(grey, cv2.CV_32F, 0, 1))
    kernel = np.ones((3, 3), np.uint8)
    inside = cv2.erode(camera.valid_mask().astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    boundary = (cv2.dilate(frame.labels, kernel) != cv2.erode(frame.labels, kernel)) & inside
    interior = ~cv2.dilate(boundary.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool) & inside
    assert np.median(magnitude[boundary]) > 2.0 * np.median(magnitude[interior])


def test_agents_move_and_only_they_change_a_still_view(dynamic_sim):
    camera = pal_camera(320, 240)
    renderer = dynamic_sim.renderer(camera)
    T = dynamic_sim.motion.T_world_cam(0.0)
    first, second = renderer.render(T, 0.0), renderer.render(T, 1.0)
    changed = first.labels != second.labels
    assert first.moving.any() and second.moving.any()
    assert changed.sum() > 20
    assert np.all(first.moving[changed] | second.moving[changed])
    positions = dynamic_sim.agents.positions(0.0), dynamic_sim.agents.positions(1.0)
    assert np.median(np.linalg.norm(positions[1] - positions[0], axis=1)) > 0.5


def test_campus_dynamic_agents_fill_a_realistic_share_of_the_view(dynamic_sim):
    sim = dynamic_sim
    renderer = sim.renderer(pal_camera(320, 240))
    share = np.mean([renderer.render(sim.motion.T_world_cam(t), t).moving[renderer.camera.valid_mask()].mean()
                     for t in (0.0, 5.0, 10.0, 15.0)])
    assert 0.02 < share < 0.4


def test_same_seed_same_output_other_seed_other_world(make_simulation):
    camera = pal_camera(160, 120)
    a, b, c = (make_simulation("campus-dynamic", seed) for seed in (7, 7, 8))
    assert np.array_equal(a.world.mesh.triangles, b.world.mesh.triangles)
    assert a.world.mesh.triangles.shape != c.world.mesh.triangles.shape or not np.array_equal(
        a.world.mesh.triangles, c.world.mesh.triangles)
    frames = [sim.render_frame(sim.renderer(camera), 4) for sim in (a, b, c)]
    assert np.array_equal(frames[0].image, frames[1].image)
    assert np.array_equal(frames[0].labels, frames[1].labels)
    assert not np.array_equal(frames[0].image, frames[2].image)


def test_agent_poses_computed_together_match_each_agent(dynamic_sim):
    agents = dynamic_sim.agents
    for t in (0.0, 3.7):
        one_by_one = np.array([a.pose(t)[0] for a in agents.agents])
        assert np.allclose(agents.positions(t), one_by_one)
    mesh = agents.mesh_at(2.0).mesh
    assert len(mesh) == sum(len(a.template) for a in agents.agents)
    assert set(np.unique(mesh.class_ids)) <= {SimClass.CAR, SimClass.PERSON, SimClass.RIDER, SimClass.BICYCLE}


def test_casting_only_rays_near_agents_loses_no_agent_pixel(dynamic_sim, monkeypatch):
    renderer = dynamic_sim.renderer(pal_camera(320, 240))
    T = dynamic_sim.motion.T_world_cam(2.0)
    culled = renderer.render(T, 2.0)
    monkeypatch.setattr(renderer, "_agent_rays", lambda *args: np.arange(len(renderer._pixel_index)))
    full = renderer.render(T, 2.0)
    assert full.moving.any()
    assert np.array_equal(culled.labels, full.labels) and np.array_equal(culled.image, full.image)


def test_a_frame_does_not_depend_on_the_frames_rendered_before(dynamic_sim):
    camera = pal_camera(160, 120)
    used = dynamic_sim.renderer(camera)
    for index in (3, 40):  # other agents near the camera, more or fewer triangles
        dynamic_sim.render_frame(used, index)
    again = dynamic_sim.render_frame(used, 7)
    fresh = dynamic_sim.render_frame(dynamic_sim.renderer(camera), 7)
    assert again.moving.any()
    for field in ("image", "labels", "moving"):
        assert np.array_equal(getattr(again, field), getattr(fresh, field)), field
    assert np.array_equal(again.depth_m, fresh.depth_m, equal_nan=True)
