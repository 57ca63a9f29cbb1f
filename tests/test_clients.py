"""The training stacks researchers reach the env through, with the real
libraries: SuperSuit's vector conversion, which pickles the env to copy it
(and with num_cpus > 0 ships the copies to worker processes)."""

import numpy as np
import robocover
import supersuit as ss


def _play(num_cpus: int) -> list[tuple[np.ndarray, np.ndarray]]:
    env = robocover.parallel_env(n_robots=3, max_cycles=20)
    vec = ss.concat_vec_envs_v1(
        ss.pettingzoo_env_to_vec_env_v1(env), 2, num_cpus=num_cpus, base_class="gymnasium"
    )
    try:
        obs, _ = vec.reset(seed=0)
        assert obs.shape == (6, 286) and vec.num_envs == 6
        out = []
        rng = np.random.default_rng(0)
        for _ in range(30):
            obs, rewards, terminated, truncated, _ = vec.step(rng.integers(0, 3, vec.num_envs))
            out.append((obs.copy(), rewards.copy()))
        return out
    finally:
        vec.close()


def test_supersuit_vector_envs_in_process_and_in_workers_agree():
    here, workers = _play(0), _play(2)
    for (a, ra), (b, rb) in zip(here, workers):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(ra, rb)
    assert any(r.any() for _, r in here)
