"""Synthetic PAL sequences with exact ground truth (`semvo simulate`).

Modules, in the order data flows:
  textures.py   tileable procedural textures (numpy noise) in one mip-mapped atlas, calibrated
                per class against CamVid (docs/simulator.md)
  meshes.py     triangle meshes with class, texture, tint and texture coordinates per triangle
  world.py      the static street world from a seed (roads, markings, crosswalks, curbs,
                sidewalks, grass, buildings, walls, fences, hedges, trees, poles, signs, parked cars)
  paths.py      rounded-rectangle loops and to-and-fro segments, evaluated by arc length
  agents.py     articulated pedestrians (walking gait), pedalling cyclists, cars (poses pure
                functions of time; speed 0 = standing still)
  traffic.py    spawning the agents of a world at a density: per block, groups, standing people,
                and the crowd on the camera's own sidewalk (walkers, crossers, an escort)
  motion.py     camera trajectories T_world_cam(t) (robot, vehicle, rapid motion) with vibration
  render.py     Embree ray casting through any semvo Camera -> image, labels, depth, moving mask;
                vignetting, motion blur over the exposure
  scenarios.py  named presets and BENCHMARK_SUITE
  writer.py     the sequence folder (images, semantics, motion masks, depth), frame by frame
  simulate.py   one run: Simulation (world, agents, motion) and simulate_sequence (worker processes)
  cli.py        `semvo simulate`
  preview.py    label maps in class colours, overlays (docs pictures)
  label_noise.py  gt labels corrupted as a segmentation network errs (`semvo corrupt-labels`)
Apart from the street simulator: cylinder.py, a real panorama on a cylinder (real texture with
exact ground truth, used by the odometry tests and benchmarks).

World frame: z up, x east, y north, metres; ground (road surface) at z = 0. The PAL is mounted
axis-up: camera frame = body frame (x forward, y left, z up) when level.
"""
