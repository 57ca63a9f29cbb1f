import numpy as np
import pytest
import robocover


@pytest.fixture
def warehouse():
    env = robocover.parallel_env(scenario="warehouse", n_robots=3)
    env.reset(seed=0)
    return env


def random_legal_actions(env, rng):
    """One uniformly drawn legal action per live agent."""
    masks = env.action_masks()
    return {
        a: int(rng.choice(np.flatnonzero(masks[env.possible_agents.index(a)]))) for a in env.agents
    }
