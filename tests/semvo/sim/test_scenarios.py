"""Scenario presets: scaling the moving agents (`semvo simulate --agent-density`)."""

import math

import numpy as np
import pytest

from semvo.errors import SemvoError
from semvo.sim.scenarios import get_scenario, with_agent_density
from semvo.sim.traffic import AgentDensity


def test_scaling_multiplies_every_rate():
    density = AgentDensity(pedestrians=30.0, crossing=8.0, cyclists=4.0, cars=7.0)
    assert density.scaled(2.5) == AgentDensity(75.0, 20.0, 10.0, 17.5)
    assert density.scaled(0) == AgentDensity()


@pytest.mark.parametrize("factor", [-1.0, math.nan, math.inf])
def test_a_bad_factor_is_a_clear_error(factor):
    with pytest.raises(SemvoError, match="--agent-density"):
        with_agent_density(get_scenario("campus-dynamic"), factor)


def test_factor_one_is_the_scenario_itself():
    scenario = get_scenario("campus-dynamic")
    assert with_agent_density(scenario, 1.0) is scenario


def test_density_changes_only_the_agents(make_simulation):
    """Factor 0 is the static twin (same world and path, no agents); factor 3 about triples them."""
    base = make_simulation("campus-dynamic")
    scenario = base.scenario
    twin = make_simulation("campus-dynamic", agents=with_agent_density(scenario, 0).agents)
    crowd = make_simulation("campus-dynamic", agents=with_agent_density(scenario, 3).agents)
    assert len(twin.agents.agents) == 0
    assert 2.5 < len(crowd.agents.agents) / len(base.agents.agents) < 3.5
    for other in (twin, crowd):
        np.testing.assert_array_equal(other.world.mesh.triangles, base.world.mesh.triangles)
        for t in (0.0, 7.3, 30.0):
            np.testing.assert_array_equal(other.motion.T_world_cam(t), base.motion.T_world_cam(t))
    assert "moving agents x3" in with_agent_density(scenario, 3).description
