"""Benchmark suites: TOML files that name what to play and what to report.

A suite is read and checked whole before anything runs, so that a typo is
one clear error instead of a half-finished sweep. The keys:

    description = "..."                     # optional
    seeds = 10                              # 0..9; or [3, 7]; or {first = 100, count = 10}
    robots = [1, 3, 5, 8]
    sensors = [{sensor = "lidar", k = 2}, {sensor = "footprint", k = 1}]
    scenarios = ["warehouse", {name = "random", map_size = 50, label = "random-50m"}]
    maps = ["maps", {path = "one.map", resolution = 0.25}]   # files or folders
    max_cycles = 400                        # optional; default: each episode's own
    metrics = ["steps_to_full", "cpr_at_50"]
    [[policies]]
    policy = "mcts"                         # mcts, greedy, sweep, random or ppo
    label = "mcts-300"                      # default: the policy's name
    iterations = 300                        # the policy's parameters
    robots = [1, 3]                         # optional: only these team sizes
    sensors = ["lidar"]                     # optional: only these sensors

Two entries may share a label when they name the same policy and
parameters and play different team sizes or sensors: their cells make one
column (a costly policy played at every team size on one sensor and at a
few on the other).

Paths (maps, a PPO checkpoint) are taken relative to the suite file.
"""

from __future__ import annotations

import hashlib
import os
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from .. import _core
from ..errors import SuiteError
from ..policies import POLICIES

if sys.version_info >= (3, 11):
    import tomllib
else:  # the same parser, before it joined the standard library
    import tomli as tomllib

#: Built-in suites live in robocover/suites/NAME.toml.
SUITES_PACKAGE = "robocover.suites"
#: Map files a `maps` folder contributes, by suffix.
MAP_SUFFIXES = (".map", ".yaml", ".yml", ".png", ".pgm", ".npy")

#: Every metric a suite may report (each row holds them all), with the
#: leaderboard's column title.
METRICS = {
    "steps_to_full": "steps to full",
    "makespan_lb1": "makespan / LB1",
    "overlap_max": "overlap_max",
    "cpr": "final CPR",
    "coverage_k1": "coverage k=1",
    "cpr_at_25": "CPR at 25",
    "cpr_at_50": "CPR at 50",
    "cpr_at_100": "CPR at 100",
    "makespan": "makespan (s)",
    "path_length_max": "longest path (m)",
    "path_length_mean": "mean path (m)",
    "contacts": "contacts",
    "masked_actions": "masked actions",
    "latency_p50_ms": "latency p50 (ms)",
    "latency_p90_ms": "latency p90 (ms)",
    "latency_p99_ms": "latency p99 (ms)",
    "wall_time_s": "wall time (s)",
}

#: Each policy's parameters and their types. MCTS searches to its iteration
#: count on one thread: a time limit would make results depend on the
#: machine, and workers, not threads, spread the load.
POLICY_PARAMS: dict[str, dict[str, tuple[type, ...]]] = {
    "mcts": {
        "iterations": (int,),
        "c": (int, float),
        "depth": (int,),
        "mode": (str,),
        "overlap_weight": (int, float),
        "reuse": (bool,),
        "replan_components": (int,),
        "cleanup_cpr": (int, float),
    },
    "greedy": {},
    "sweep": {},
    "random": {},
    "ppo": {"checkpoint": (str,), "stochastic": (bool,)},
}

SENSORS = ("lidar", "footprint")
_TOP_KEYS = {
    "description",
    "seeds",
    "robots",
    "sensors",
    "scenarios",
    "maps",
    "max_cycles",
    "metrics",
    "policies",
}


@dataclass(frozen=True)
class Source:
    """Where a cell's map comes from: a built-in scenario (with its options)
    or a map file."""

    label: str
    scenario: str | None = None
    map_size: float | None = None
    map_path: str | None = None
    map_sha256: str | None = None
    resolution: float | None = None


@dataclass(frozen=True)
class PolicySpec:
    label: str
    kind: str
    params: dict[str, Any]
    robots: tuple[int, ...] | None = None
    sensors: tuple[str, ...] | None = None
    #: For ppo: the checkpoint's file hash (it keys the cells).
    checkpoint_sha256: str | None = None

    def plays(self, n: int, sensor: str) -> bool:
        """Whether this entry plays team size ``n`` with ``sensor``."""
        return (self.robots is None or n in self.robots) and (
            self.sensors is None or sensor in self.sensors
        )


@dataclass
class Suite:
    name: str
    path: str
    text: str
    description: str
    seeds: list[int]
    robots: list[int]
    sensors: list[tuple[str, int]]
    sources: list[Source]
    policies: list[PolicySpec]
    metrics: list[str]
    max_cycles: int | None
    notes: list[str] = field(default_factory=list)


def builtin_suites() -> list[str]:
    """Names of the suites shipped in the package."""
    folder = resources.files(SUITES_PACKAGE)
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def suite_file(name_or_path: str | os.PathLike) -> Path:
    """A built-in suite's file by name, or the file at a path."""
    text = os.fspath(name_or_path)
    if text in builtin_suites():
        return Path(str(resources.files(SUITES_PACKAGE) / f"{text}.toml"))
    path = Path(text)
    if not path.exists():
        raise SuiteError(
            f"no suite {text!r}: not a file, nor a built-in suite ({', '.join(builtin_suites())})"
        )
    if not path.is_file():
        raise SuiteError(f"suite {text!r} is not a file")
    return path


def load_suite(name_or_path: str | os.PathLike, checkpoint: str | None = None) -> Suite:
    """Reads and checks a suite. ``checkpoint`` is the PPO checkpoint for
    ``ppo`` policies that name none; without one those policies are left
    out (and ``Suite.notes`` says so)."""
    path = suite_file(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise SuiteError(f"{path}: not UTF-8 text") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SuiteError(f"{path}: malformed TOML: {err}") from None
    return _check(path, text, data, checkpoint)


def _check(path: Path, text: str, data: dict, checkpoint: str | None) -> Suite:
    def fail(message: str) -> SuiteError:
        return SuiteError(f"{path}: {message}")

    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise fail(f"unknown key {unknown[0]!r}; expected {', '.join(sorted(_TOP_KEYS))}")
    for key in ("seeds", "robots", "sensors", "policies", "metrics"):
        if key not in data:
            raise fail(f"missing key {key!r}")
    base = path.parent
    notes: list[str] = []
    description = data.get("description", "")
    if not isinstance(description, str):
        raise fail("description must be a string")
    seeds = _seeds(data["seeds"], fail)
    robots = _int_list(data["robots"], "robots", 1, 64, fail)
    sensors = _sensors(data["sensors"], fail)
    sources = _scenarios(data.get("scenarios", []), fail)
    sources += _maps(data.get("maps", []), base, fail)
    if not sources:
        raise fail("no scenarios and no maps: give at least one")
    labels = [s.label for s in sources]
    dup = next((x for x in labels if labels.count(x) > 1), None)
    if dup is not None:
        raise fail(f"two scenarios or maps are called {dup!r}; give one a label")
    max_cycles = data.get("max_cycles")
    if max_cycles is not None and (
        not isinstance(max_cycles, int) or isinstance(max_cycles, bool) or max_cycles < 1
    ):
        raise fail(f"max_cycles must be a whole number >= 1, got {max_cycles!r}")
    metrics = data["metrics"]
    if not isinstance(metrics, list) or not metrics:
        raise fail("metrics must be a non-empty list of metric names")
    for m in metrics:
        if m not in METRICS:
            raise fail(f"unknown metric {m!r}; expected one of {', '.join(METRICS)}")
    policies = _policies(data["policies"], base, checkpoint, robots, sensors, fail, notes)
    if not policies:
        raise fail("no policy left to play")
    return Suite(
        name=path.stem,
        path=str(path),
        text=text,
        description=description,
        seeds=seeds,
        robots=robots,
        sensors=sensors,
        sources=sources,
        policies=policies,
        metrics=list(metrics),
        max_cycles=max_cycles,
        notes=notes,
    )


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _seeds(value: Any, fail) -> list[int]:
    if _is_int(value):
        if not 1 <= value <= 100_000:
            raise fail(f"seeds must be a count in [1, 100000], got {value}")
        return list(range(value))
    if isinstance(value, dict):
        if set(value) != {"first", "count"}:
            raise fail("seeds as a table takes exactly first and count")
        first, count = value["first"], value["count"]
        if not (_is_int(first) and _is_int(count)) or first < 0 or not 1 <= count <= 100_000:
            raise fail("seeds: first must be >= 0 and count in [1, 100000]")
        if first + count > 2**63:
            raise fail("seeds must stay below 2^63")
        return list(range(first, first + count))
    seeds = _int_list(value, "seeds", 0, 2**63 - 1, fail)
    if len(set(seeds)) != len(seeds):
        raise fail("seeds lists a seed twice")
    return seeds


def _int_list(value: Any, name: str, lo: int, hi: int, fail) -> list[int]:
    if not isinstance(value, list) or not value:
        raise fail(f"{name} must be a non-empty list of whole numbers")
    for v in value:
        if not _is_int(v) or not lo <= v <= hi:
            raise fail(f"{name}: {v!r} is not a whole number in [{lo}, {hi}]")
    return list(value)


def _sensors(value: Any, fail) -> list[tuple[str, int]]:
    if not isinstance(value, list) or not value:
        raise fail('sensors must be a list like [{sensor = "lidar", k = 2}]')
    out = []
    for item in value:
        if not isinstance(item, dict) or set(item) != {"sensor", "k"}:
            raise fail(f"each sensor is a table of sensor and k, got {item!r}")
        if item["sensor"] not in SENSORS:
            raise fail(f"unknown sensor {item['sensor']!r}; expected {' or '.join(SENSORS)}")
        if not _is_int(item["k"]) or not 1 <= item["k"] <= 254:
            raise fail(f"sensor k must be a whole number in [1, 254], got {item['k']!r}")
        out.append((item["sensor"], item["k"]))
    if len(set(out)) != len(out):
        raise fail("sensors lists one sensor and k twice")
    return out


def _scenarios(value: Any, fail) -> list[Source]:
    if not isinstance(value, list):
        raise fail("scenarios must be a list of names or tables")
    known = list(_core.scenario_names())
    out = []
    for item in value:
        if isinstance(item, str):
            item = {"name": item}
        if not isinstance(item, dict) or "name" not in item:
            raise fail(f"a scenario is a name or a table with a name, got {item!r}")
        extra = set(item) - {"name", "label", "map_size"}
        if extra:
            raise fail(f"scenario {item['name']!r}: unknown key {sorted(extra)[0]!r}")
        name = item["name"]
        if name not in known:
            raise fail(f"unknown scenario {name!r}; expected one of {', '.join(known)}")
        size = item.get("map_size")
        if size is not None:
            if name != "random":
                raise fail(f"scenario {name!r}: map_size sizes the random scenario only")
            if (
                not isinstance(size, (int, float))
                or isinstance(size, bool)
                or not 10 <= size <= 100
            ):
                raise fail(f"scenario {name!r}: map_size must be in [10, 100] m, got {size!r}")
            size = float(size)
        label = item.get("label", name if size is None else f"{name}-{size:g}m")
        if not isinstance(label, str) or not label:
            raise fail(f"scenario {name!r}: label must be a non-empty string")
        out.append(Source(label=label, scenario=name, map_size=size))
    return out


def _maps(value: Any, base: Path, fail) -> list[Source]:
    if not isinstance(value, list):
        raise fail("maps must be a list of paths or tables")
    out = []
    for item in value:
        if isinstance(item, str):
            item = {"path": item}
        if not isinstance(item, dict) or not isinstance(item.get("path"), str):
            raise fail(f"a map is a path or a table with a path, got {item!r}")
        extra = set(item) - {"path", "resolution"}
        if extra:
            raise fail(f"map {item['path']!r}: unknown key {sorted(extra)[0]!r}")
        resolution = item.get("resolution")
        if resolution is not None and (
            not isinstance(resolution, (int, float))
            or isinstance(resolution, bool)
            or resolution <= 0
        ):
            raise fail(f"map {item['path']!r}: resolution must be a number > 0")
        where = (base / item["path"]).resolve()
        if where.is_dir():
            files = sorted(p for p in where.iterdir() if p.suffix.lower() in MAP_SUFFIXES)
            if not files:
                raise fail(f"map folder {where} holds no map files ({', '.join(MAP_SUFFIXES)})")
        elif where.is_file():
            files = [where]
        else:
            raise fail(f"map {item['path']!r}: no such file or folder ({where})")
        for f in files:
            out.append(
                Source(
                    label=f.stem,
                    map_path=str(f),
                    map_sha256=file_sha256(f),
                    resolution=None if resolution is None else float(resolution),
                )
            )
    return out


def _policies(value, base, checkpoint, robots, sensors, fail, notes) -> list[PolicySpec]:
    if not isinstance(value, list) or not value:
        raise fail("policies must be a list of tables ([[policies]])")
    out: list[PolicySpec] = []
    for item in value:
        if not isinstance(item, dict) or "policy" not in item:
            raise fail(f"each [[policies]] entry needs policy = NAME, got {item!r}")
        kind = item["policy"]
        if kind not in POLICY_PARAMS:
            raise fail(f"unknown policy {kind!r}; expected one of {', '.join([*POLICIES, 'ppo'])}")
        label = item.get("label", kind)
        if not isinstance(label, str) or not label:
            raise fail(f"policy {kind!r}: label must be a non-empty string")
        allowed = POLICY_PARAMS[kind]
        params = {}
        for key, v in item.items():
            if key in ("policy", "label", "robots", "sensors"):
                continue
            if key not in allowed:
                why = ""
                if kind == "mcts" and key in ("time_limit", "threads", "seed"):
                    why = " (the bench searches to the iteration count on one thread, seeded "
                    why += "from the cell, so results do not depend on the machine)"
                names = ", ".join(allowed) or "none"
                raise fail(f"policy {label!r}: unknown parameter {key!r}{why}; it takes {names}")
            types = allowed[key]
            if not isinstance(v, types) or (bool not in types and isinstance(v, bool)):
                raise fail(f"policy {label!r}: {key} must be {types[0].__name__}, got {v!r}")
            params[key] = v
        only_robots = item.get("robots")
        if only_robots is not None:
            only_robots = tuple(_int_list(only_robots, f"policy {label!r} robots", 1, 64, fail))
        only_sensors = item.get("sensors")
        if only_sensors is not None:
            if not isinstance(only_sensors, list) or any(s not in SENSORS for s in only_sensors):
                raise fail(f"policy {label!r}: sensors must list lidar and/or footprint")
            only_sensors = tuple(only_sensors)
        digest = None
        if kind == "ppo":
            given = params.get("checkpoint") or checkpoint
            if not given:
                notes.append(f"{label}: no checkpoint given (--checkpoint), left out")
                continue
            ckpt = (base / given).resolve() if "checkpoint" in params else Path(given).resolve()
            if not ckpt.is_file():
                raise fail(f"policy {label!r}: no checkpoint file {str(ckpt)!r}")
            params["checkpoint"] = str(ckpt)
            digest = file_sha256(ckpt)
        spec = PolicySpec(
            label=label,
            kind=kind,
            params=params,
            robots=only_robots,
            sensors=only_sensors,
            checkpoint_sha256=digest,
        )
        for other in (p for p in out if p.label == label):
            if (other.kind, other.params, other.checkpoint_sha256) != (kind, params, digest):
                raise fail(
                    f"two policies are labelled {label!r} with different settings; "
                    "give each a distinct label"
                )
            both = [
                (n, sensor)
                for n in robots
                for sensor, _ in sensors
                if spec.plays(n, sensor) and other.plays(n, sensor)
            ]
            if both:
                n, sensor = both[0]
                raise fail(
                    f"policy {label!r} is listed twice for the same team size and sensor "
                    f"(N = {n}, {sensor})"
                )
        out.append(spec)
    return out


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
