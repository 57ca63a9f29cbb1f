"""The engine loaded by a thread that has since ended: a background import
(a lazy loader, a worker that warms up) must leave an engine that every
later thread can use, the engine's own pool threads included."""

import subprocess
import sys
import textwrap

LOADED_IN_A_THREAD = textwrap.dedent(
    """
    import threading

    def load():
        import robocover  # noqa: F401

    loader = threading.Thread(target=load)
    loader.start()
    loader.join()

    import robocover

    env = robocover.parallel_env(scenario="random")
    env.reset(seed=0)
    vec = robocover.VectorEnv(num_envs=4, threads=2)
    vec.reset(seed=0)
    robocover.MCTSPolicy(iterations=50, threads=2).act(env)
    print("ok")
    """
)


def test_the_engine_works_after_the_thread_that_loaded_it_has_ended():
    # Three processes: the crash this guards against (an allocator that
    # kept the loading thread's state) struck most runs, not every one.
    for _ in range(3):
        done = subprocess.run(
            [sys.executable, "-c", LOADED_IN_A_THREAD], capture_output=True, text=True, timeout=120
        )
        assert done.returncode == 0 and done.stdout == "ok\n", done.stderr[-2000:]
