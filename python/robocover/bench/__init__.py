"""Benchmark suites: ``robocover.bench.run(suite, out=..., backend=...,
workers=...)`` plays every cell of a suite (a TOML file, or a built-in one
by name: ``builtin_suites()``) and writes one row per episode
(``results.parquet``, ``results.csv``), ``run.json``, ``leaderboard.md``
and plots; ``robocover.bench.report(out)`` rebuilds the report from the
saved rows. The same as ``robocover bench SUITE`` on the command line.

Needs the ``bench`` extra (pyarrow, tqdm, ray): ``pip install 'robocover[bench]'``.
"""

from .runner import report, run
from .suite import METRICS, Suite, builtin_suites, load_suite

__all__ = ["METRICS", "Suite", "builtin_suites", "load_suite", "report", "run"]
