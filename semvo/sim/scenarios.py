"""Named simulation scenarios (presets) and the benchmark suite.

A scenario fixes the world layout, how the camera moves, how many agents move, the lighting and
the sensor; the seed then draws one world, one path start and one set of agents.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from semvo.errors import SemvoError
from semvo.sim.motion import MotionProfile
from semvo.sim.render import Lighting
from semvo.sim.traffic import AgentDensity
from semvo.sim.world import WorldParams


@dataclass(frozen=True)
class Scenario:
    """A named simulation preset."""

    name: str
    """what `--scenario` takes"""
    description: str
    """one line, shown by `semvo simulate --list` and written to meta.yaml"""
    world: WorldParams = field(default_factory=WorldParams)
    """world layout"""
    motion: MotionProfile = field(default_factory=MotionProfile)
    """camera motion profile"""
    agents: AgentDensity = field(default_factory=AgentDensity)
    """moving agents per block"""
    lighting: Lighting = field(default_factory=Lighting)
    """sun, ambient, sky, haze"""
    frames: int = 600
    """default number of frames"""
    resolution: tuple[int, int] = (1280, 960)
    """default image size (width, height); the PAL calibration is scaled to it"""
    rate_hz: float = 10.0
    """frame rate"""
    noise_std: float = 4.0
    """sensor noise (standard deviation before the blur), grey levels"""
    exposure_ms: float = 8.0
    """shutter time: camera and agent motion during it blur the image (0 = none). A vehicle
    camera keeps it short: at 7 m/s, 8 ms smear a parked car 2 m away over 20 px at 1280x960"""
    vignetting: float = 0.25
    """relative darkening at the image's outer edge (Renderer's vignetting)"""
    exposure_drift: float = 0.0
    """relative amplitude of a slow exposure (gain) drift, 0 = constant exposure"""
    exposure_period_s: float = 25.0
    """period of the exposure drift"""

    def gain(self, t: float) -> float:
        """Exposure gain at time t (s)."""
        return 1.0 + self.exposure_drift * math.sin(2 * math.pi * t / self.exposure_period_s)


ROBOT = MotionProfile()
VEHICLE = MotionProfile(on_road=True, height_m=1.8, speed_mps=7.0, corner_radius_m=7.0, vibration_deg=0.3,
                        vibration_hz=3.0, bob_m=0.01)
RAPID = MotionProfile(speed_mps=1.3, yaw_sweep_deg=50.0, yaw_sweep_hz=0.35, shake_deg=2.0, shake_hz=5.0,
                      vibration_deg=1.0)
CAMPUS = WorldParams(block_kinds=(0.3, 0.5, 0.2))
STREET = WorldParams(block_kinds=(0.8, 0.15, 0.05), parked_cars_per_100m=6.0)

SCENARIOS: tuple[Scenario, ...] = (
    Scenario("campus-static", "mobile robot (0.65 m, 1 m/s) on campus sidewalks; nothing moves",
             world=CAMPUS, motion=ROBOT),
    Scenario("campus-dynamic", "mobile robot on campus sidewalks among many walking pedestrians, "
             "cyclists and driving cars", world=CAMPUS, motion=ROBOT,
             agents=AgentDensity(pedestrians=30.0, crossing=8.0, cyclists=4.0, cars=7.0, standing=4.0,
                                 groups=3.0)),
    Scenario("street-vehicle", "car-mounted camera (1.8 m, 7 m/s) in city streets with traffic, "
             "exposure drift", world=STREET, motion=VEHICLE,
             agents=AgentDensity(pedestrians=6.0, crossing=1.5, cyclists=1.5, cars=3.0),
             exposure_ms=2.0, exposure_drift=0.12),
    Scenario("rapid-motion", "hand-held style: fast yaw sweeps (50 deg, 0.35 Hz) and 2 deg shaking "
             "while walking a campus", world=CAMPUS, motion=RAPID,
             agents=AgentDensity(pedestrians=6.0, crossing=1.0, cyclists=1.0, cars=1.5), exposure_drift=0.08),
    Scenario("campus-crowd", "mobile robot on a busy campus walkway: pedestrians and groups walking "
             "with it, towards it and across at 1-4 m, a group walking along at its speed, cyclists, "
             "cars on the road, some parked", world=CAMPUS, motion=ROBOT,
             agents=AgentDensity(pedestrians=30.0, crossing=8.0, cyclists=4.0, cars=7.0, standing=4.0,
                                 groups=3.0, path_walkers=12.0, path_groups=3.0, path_standing=2.0,
                                 path_crossers=3.0, escort=3.0)),
)

BENCHMARK_SUITE: list[tuple[str, int]] = [
    ("campus-static", 1), ("campus-static", 2), ("campus-dynamic", 1), ("campus-dynamic", 2),
    ("street-vehicle", 1), ("rapid-motion", 1),
]
"""(scenario name, seed) pairs that `semvo bench` runs; each at its default frames (600 = 60 s)."""


def with_agent_density(scenario: Scenario, factor: float) -> Scenario:
    """`scenario` with `factor` times its moving agents (`semvo simulate --agent-density`).

    The world, the camera path and the sensor noise do not depend on the agents, so factor 0 is
    the scenario's *static twin* and factor 2 the same run in twice the traffic. Raises
    SemvoError for a negative or non-finite factor."""
    if factor == 1:
        return scenario
    try:
        agents = scenario.agents.scaled(factor)
    except ValueError as exc:
        raise SemvoError(f"--agent-density: {exc}") from None
    return replace(scenario, agents=agents,
                   description=f"{scenario.description}; moving agents x{factor:g}")


def scenario_names() -> list[str]:
    return [s.name for s in SCENARIOS]


def get_scenario(name: str) -> Scenario:
    """The scenario called `name`; raises SemvoError naming the known ones."""
    for scenario in SCENARIOS:
        if scenario.name == name:
            return scenario
    raise SemvoError(f"unknown scenario '{name}' (known: {', '.join(scenario_names())})")
