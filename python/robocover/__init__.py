"""robocover: multi-robot area coverage with a Rust engine.

>>> import robocover
>>> env = robocover.parallel_env(scenario="warehouse", n_robots=3)
>>> obs, infos = env.reset(seed=0)
>>> obs["robot_0"].shape
(286,)
"""

from __future__ import annotations

import gymnasium

from . import _core
from .errors import (
    ActionError,
    BenchError,
    ConcurrentUseError,
    ConfigError,
    MapError,
    RobocoverError,
    RunError,
    StartError,
    SuiteError,
)
from .maps import Map, load_map
from .parallel import CoverageEnv, env, parallel_env, raw_env
from .policies import POLICIES, GreedyPolicy, MCTSPolicy, RandomPolicy, SweepPolicy, make_policy
from .vector import CoverageVectorEnv, RobotVecEnv, VectorEnv

__version__ = _core.__version__


def scenarios() -> list[str]:
    """Names of the built-in scenarios."""
    return list(_core.scenario_names())


def scenario_info(name: str) -> dict:
    """Description, default team size, episode length and start zone of a scenario."""
    return dict(_core.scenario_info(name))


if "robocover/Coverage-v0" not in gymnasium.registry:
    gymnasium.register(
        id="robocover/Coverage-v0",
        entry_point="robocover.gym_env:CoverageGymEnv",
        vector_entry_point="robocover.vector:CoverageVectorEnv",
    )

__all__ = [
    "ActionError",
    "BenchError",
    "ConcurrentUseError",
    "ConfigError",
    "CoverageEnv",
    "GreedyPolicy",
    "SweepPolicy",
    "MCTSPolicy",
    "Map",
    "MapError",
    "POLICIES",
    "RandomPolicy",
    "RobocoverError",
    "RunError",
    "RobotVecEnv",
    "StartError",
    "SuiteError",
    "VectorEnv",
    "CoverageVectorEnv",
    "env",
    "load_map",
    "make_policy",
    "parallel_env",
    "raw_env",
    "scenario_info",
    "scenarios",
]
