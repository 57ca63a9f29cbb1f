"""The engine after a fork: its thread pools start again in the child, so
gymnasium's AsyncVectorEnv works with every start method and matches
SyncVectorEnv step for step."""

import functools
import os
import time

import gymnasium
import numpy as np
import pytest
import robocover
from robocover.gym_env import CoverageGymEnv


def _wait(pid: int, seconds: float) -> int | None:
    """The child's exit status, or None if it is still running after `seconds`."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        time.sleep(0.05)
    return None


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")
def test_a_forked_child_builds_and_steps_envs():
    # The parent's first reset starts the engine's pool; the child's map
    # tables (a procedural scenario builds them at every reset), vector env
    # and planner all need threads the fork did not copy.
    env = robocover.parallel_env()
    env.reset(seed=0)
    vec = robocover.VectorEnv(num_envs=2, threads=2)
    vec.reset(seed=0)
    pid = os.fork()
    if pid == 0:
        code = 1  # an exception in the child fails the test too
        try:
            child = robocover.parallel_env(scenario="random")
            child.reset(seed=1)
            vec.reset(seed=1)
            robocover.MCTSPolicy(iterations=20, threads=2).act(env)
            code = 0
        finally:
            os._exit(code)
    status = _wait(pid, 60)
    if status is None:
        os.kill(pid, 9)
        os.waitpid(pid, 0)
    assert status == 0, "the forked child hung or failed"


@pytest.mark.parametrize("context", ["fork", "spawn", "forkserver"])
def test_async_vector_env_matches_sync_step_for_step(context):
    robocover.parallel_env().reset(seed=0)  # the parent's pool is running
    make = functools.partial(CoverageGymEnv, scenario="random", n_robots=2, max_cycles=15)
    fns = [make] * 3
    sync = gymnasium.vector.SyncVectorEnv(fns)
    asyn = gymnasium.vector.AsyncVectorEnv(fns, context=context)
    try:
        a, _ = sync.reset(seed=4)
        b, _ = asyn.reset(seed=4)
        np.testing.assert_array_equal(a, b)
        rng = np.random.default_rng(0)
        for _ in range(20):
            actions = rng.integers(0, 3, size=(3, 2))
            a, ra, ta, ua, _ = sync.step(actions)
            b, rb, tb, ub, _ = asyn.step(actions)
            np.testing.assert_array_equal(a, b)
            np.testing.assert_array_equal(ra, rb)
            np.testing.assert_array_equal(ta | ua, tb | ub)
    finally:
        sync.close()
        asyn.close(terminate=True)
