"""The exceptions robocover raises.

Each input error is also a ``ValueError``, so code that catches the builtin
keeps working; ``RobocoverError`` catches them all.
"""


class RobocoverError(Exception):
    """Base class of robocover's errors."""


class MapError(RobocoverError, ValueError):
    """A malformed map or map file (shape, dtype, values, thresholds)."""


class ConfigError(RobocoverError, ValueError):
    """A configuration value out of its domain, or an unknown key."""


class StartError(RobocoverError, ValueError):
    """Start poses that cannot hold: in an obstacle, off the map, overlapping."""


class ActionError(RobocoverError, ValueError):
    """An action outside the action space, for an unknown agent, or of a wrong type."""


class RunError(RobocoverError, ValueError):
    """A run folder whose ``run.json`` or ``episode.npz`` is malformed, or
    names a map file it may not (see ``robocover render --trust``)."""


class ConcurrentUseError(RobocoverError, RuntimeError):
    """A call on an env, vector env or planner while another thread's call
    on it runs; each thread needs its own."""


class SuiteError(RobocoverError, ValueError):
    """A benchmark suite that cannot run: malformed TOML, an unknown policy,
    scenario, metric or key, or a value out of its domain."""


class BenchError(RobocoverError):
    """A benchmark run that cannot start or go on: an output folder that is
    a file or not writable, results of another run in it, an unreachable
    Ray cluster."""
