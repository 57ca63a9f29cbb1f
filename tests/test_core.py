"""What the binding hands back."""

import subprocess
import sys

import numpy as np
import robocover


def test_step_result_names_every_part():
    env = robocover.parallel_env(action_set="raw")
    env.reset(seed=0)
    forward_legal = bool(env.action_masks()[0, 0])
    step = env._core.step([0, 7, 7])
    assert step.observations.shape == (3, 286) and step.observations.dtype == np.float32
    assert step.masks.shape == (3, 15) and step.masks.dtype == np.int8
    assert step.reward == step.reward_coverage + step.reward_time + step.reward_contact
    # Hold (7) is always legal in raw.
    assert step.masked == [not forward_legal, False, False]
    assert step.cpr == env._core.cpr and isinstance(step.contacts, int)
    assert step.terminated is False and step.truncated is False


def test_import_leaves_the_heavy_optional_libraries_unloaded():
    # `import robocover` runs in every worker process a vector env or a
    # trainer spawns; scipy (plans), matplotlib (pictures) and torch load
    # when something needs them.
    probe = (
        "import sys, robocover; "
        "print(sorted(m for m in ('scipy', 'matplotlib', 'torch') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
