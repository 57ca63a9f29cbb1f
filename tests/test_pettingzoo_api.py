import pytest
import robocover
from pettingzoo.test import api_test, parallel_api_test

SCENARIOS = robocover.scenarios()


def test_builtin_scenarios_are_listed():
    assert set(SCENARIOS) >= {"warehouse", "open", "maze", "office", "random"}


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("n_robots", [1, 3, 5])
def test_parallel_api(scenario, n_robots):
    env = robocover.parallel_env(scenario=scenario, n_robots=n_robots)
    parallel_api_test(env, num_cycles=120)


@pytest.mark.parametrize("scenario", SCENARIOS)
@pytest.mark.parametrize("n_robots", [1, 3, 5])
def test_aec_api(scenario, n_robots):
    api_test(robocover.env(scenario=scenario, n_robots=n_robots), num_cycles=60)


def test_dict_observations_pass_both_apis():
    parallel_api_test(robocover.parallel_env(obs_mode="dict"), num_cycles=60)
    api_test(robocover.env(obs_mode="dict"), num_cycles=30)


def test_raw_action_set_passes_the_api():
    env = robocover.parallel_env(action_set="raw")
    assert env.action_space("robot_0").n == 15
    parallel_api_test(env, num_cycles=60)


def test_raw_env_is_the_unordered_aec_wrapper():
    env = robocover.raw_env(n_robots=2)
    env.reset(seed=3)
    assert env.agent_selection == "robot_0"
    assert isinstance(env.unwrapped, robocover.CoverageEnv)


def test_metadata_and_cached_spaces():
    env = robocover.parallel_env()
    md = env.metadata
    assert (
        md["name"]
        and md["is_parallelizable"] is True
        and "ansi" in md["render_modes"]
        and md["render_fps"] > 0
    )
    assert env.observation_space("robot_1") is env.observation_space("robot_1")
    assert env.action_space("robot_2") is env.action_space("robot_2")
    assert env.possible_agents == ["robot_0", "robot_1", "robot_2"]


def test_ansi_render_shows_the_map():
    env = robocover.parallel_env(render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    lines = text.splitlines()
    assert lines[0].startswith("step 0")
    assert len(lines) == 1 + 40 and all(len(line) == 40 for line in lines[1:])
    assert sum(line.count(ch) for line in lines for ch in "→↗↑↖←↙↓↘") == 3
    assert lines[1] == "#" * 40
