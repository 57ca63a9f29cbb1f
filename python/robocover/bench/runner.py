"""A benchmark run from start to report: check everything, run the cells
not yet saved on the chosen backend, save each row as it arrives, then
write the results and the report."""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from .. import __version__
from ..errors import BenchError
from . import backends, store
from .cells import Cell, load_payloads, make_cells
from .report import build_report
from .suite import Suite, load_suite


def run(
    suite: str | os.PathLike | Suite,
    out: str | os.PathLike | None = None,
    backend: str = "local",
    workers: int | None = None,
    resume: bool = False,
    address: str | None = None,
    checkpoint: str | None = None,
    progress: bool = True,
) -> Path:
    """Runs a suite (a built-in name, a path or a loaded :class:`Suite`)
    and writes its results and report into ``out`` (default
    ``robocover-bench/SUITE``); returns that folder. ``backend`` is
    ``"local"`` (``workers`` processes; default: one per CPU) or ``"ray"``
    (a cluster at ``address`` or ``RAY_ADDRESS``, else a local instance of
    ``workers`` CPUs). With ``resume`` the cells already saved in ``out``
    are not played again. Bad input raises a :class:`robocover.RobocoverError`
    before any file is written."""
    if backend not in backends.BACKENDS:
        raise BenchError(f"backend must be one of {', '.join(backends.BACKENDS)}, got {backend!r}")
    if workers is None:
        workers = os.cpu_count() or 1
    if not isinstance(workers, int) or isinstance(workers, bool) or not 1 <= workers <= 1024:
        raise BenchError(f"workers must be a whole number in [1, 1024], got {workers!r}")
    if not isinstance(suite, Suite):
        suite = load_suite(suite, checkpoint)
    cells = make_cells(suite)
    payloads = load_payloads(cells)
    address = backends.ray_address(address) if backend == "ray" else None
    if address is not None:
        backends.check_reachable(address)
    folder = store.output_folder(out if out is not None else Path("robocover-bench") / suite.name)
    store.clear_temporaries(folder)
    saved = store.finished_keys(folder)
    if saved and not resume:
        raise BenchError(
            f"--out {folder} holds {len(saved)} saved cells of an earlier run; "
            "pass --resume to go on with it, or choose another folder"
        )
    todo = [c for c in cells if c.key not in saved]
    if backend == "ray":
        where = backends.start_ray(address, workers)
    else:
        where = f"{workers} local worker{'s' if workers > 1 else ''}"
    try:
        _play(suite, cells, todo, payloads, folder, backend, workers, where, progress)
    finally:
        if backend == "ray":
            backends.stop_ray()
    report(folder)
    return folder


def _play(suite, cells, todo, payloads, folder, backend, workers, where, progress) -> None:
    meta = run_meta(suite, cells, backend, workers, where)
    meta["resumed_cells"] = len(cells) - len(todo)
    store.write_atomic(folder / "run.json", (json.dumps(meta, indent=1) + "\n").encode())
    for note in suite.notes:
        print(f"robocover bench: {note}", file=sys.stderr)
    if progress:
        print(
            f"robocover bench: suite {suite.name}, {len(cells)} cells "
            f"({len(cells) - len(todo)} already saved), {backend} backend on {where}",
            file=sys.stderr,
        )
    start = time.perf_counter()
    stream = (
        backends.run_ray(todo, payloads)
        if backend == "ray"
        else backends.run_local(todo, payloads, workers)
    )
    bar = _bar(len(cells), len(cells) - len(todo), progress)
    try:
        for _, row in stream:
            store.save_row(folder, row)
            bar.update(1)
    finally:
        # Ctrl-C, SIGTERM or a failed cell: the pool or the cluster's tasks stop too.
        stream.close()
        bar.close()
    meta["wall_time_s"] = round(time.perf_counter() - start, 2)
    meta["finished"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    meta["played_cells"] = len(todo)
    store.write_atomic(folder / "run.json", (json.dumps(meta, indent=1) + "\n").encode())


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _bar(total: int, done: int, show: bool):
    if not show:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, initial=done, unit="cell", smoothing=0.05, dynamic_ncols=True)


def report(out: str | os.PathLike) -> list[Path]:
    """Rebuilds results.parquet, results.csv, leaderboard.md and the plots
    of a run folder from its saved rows; returns the files written."""
    folder = Path(out)
    meta_path = folder / "run.json"
    if not meta_path.is_file():
        raise BenchError(f"{folder}: no run.json; not a folder written by robocover bench")
    try:
        meta = json.loads(meta_path.read_text())
        order, keys = meta["order"], meta["cells"]
    except (ValueError, KeyError, TypeError):
        raise BenchError(
            f"{meta_path}: malformed (not the run.json robocover bench writes)"
        ) from None
    rows = store.load_rows(folder, keys)
    if not rows:
        raise BenchError(f"{folder}: no saved rows to report")
    title = f"robocover bench: {meta['suite']['name']}"
    if len(rows) < len(keys):
        title += f" ({len(rows)} of {len(keys)} cells)"
    return build_report(folder, rows, order, title)


def run_meta(suite: Suite, cells: list[Cell], backend: str, workers: int, where: str) -> dict:
    """run.json: the machine, the package and its git revision, the suite
    (its text too) and the cells' keys in the suite's order."""
    return {
        "suite": {
            "name": suite.name,
            "path": suite.path,
            "description": suite.description,
            "text": suite.text,
            "notes": suite.notes,
        },
        "order": {
            "scenarios": [s.label for s in suite.sources],
            "robots": suite.robots,
            "sensors": [list(s) for s in suite.sensors],
            "policies": list(dict.fromkeys(p.label for p in suite.policies)),
            "metrics": suite.metrics,
        },
        "cells": [c.key for c in cells],
        "backend": backend,
        "workers": workers,
        "where": where,
        "robocover": __version__,
        "git": git_revision(),
        "machine": {
            "platform": platform.platform(),
            "machine": platform.machine(),
            "processor": platform.processor(),
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "node": platform.node(),
        },
        "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


def git_revision() -> str | None:
    """The commit the package was built from, where it runs from a git
    checkout ("-dirty" with uncommitted changes); None elsewhere."""
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return rev + ("-dirty" if dirty else "")
