"""User input into the types the engine takes.

The engine (through its binding) checks the domain of every value it is
given, in one place and with one message format; the env classes only turn
containers and numbers into the types it takes, and refuse what cannot be
turned into them. The one domain checked here is that of the seeds the
policies give numpy, which never reach the engine.
"""

from __future__ import annotations

import numbers
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from .errors import ActionError, ConfigError, StartError

# The engine's seeds are u64; a policy's seed is held to the same domain.
_SEED_MAX = 2**64 - 1


def number(name: str, value: Any) -> float:
    """A real number (not a bool) as a float."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ConfigError(f"{name} must be a number, got {value!r}")
    return float(value)


def flag(name: str, value: Any) -> bool:
    """A Python-side switch: True or False (numpy's too), nothing that merely
    converts."""
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def optional_number(name: str, value: Any) -> float | None:
    return None if value is None else number(name, value)


def policy_seed(seed: Any) -> int | None:
    """A policy's seed: None or an integer in [0, 2**64), worded as the
    engine words its own seeds' domain."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral):
        raise ConfigError(f"seed must be an integer, got {seed!r}")
    if not 0 <= int(seed) <= _SEED_MAX:
        raise ConfigError(f"seed must be in [0, {_SEED_MAX}], got {seed!r}")
    return int(seed)


def fresh_seed() -> int:
    """A seed from the operating system, for envs nobody seeded."""
    return int.from_bytes(os.urandom(8), "little")


def starts(
    poses: Sequence[Sequence[float]] | None,
) -> list[tuple[float, float, float]] | None:
    """Start poses as (x, y, theta) float triples."""
    if poses is None:
        return None
    try:
        out = [tuple(float(v) for v in pose) for pose in poses]
    except (TypeError, ValueError):
        raise StartError(
            f"starts must be a list of (x, y, theta) in metres and radians, got {poses!r}"
        ) from None
    for i, pose in enumerate(out):
        if len(pose) != 3:
            raise StartError(f"start {i} must be (x, y, theta), got {poses[i]!r}")
    return out  # type: ignore[return-value]


def int_array(value: Any, shape: tuple[int, ...], what: str = "actions") -> np.ndarray:
    """An integer array of ``shape`` as C-contiguous int64."""
    a = np.asarray(value)
    if a.dtype.kind not in "iu" or a.shape != shape:
        raise ActionError(
            f"{what} must be integers of shape {shape}, got dtype {a.dtype} and shape {a.shape}"
        )
    return np.ascontiguousarray(a, dtype=np.int64)
