"""The bench's backends side by side: one suite on the local backend and on
a local Ray instance, the same number of workers each, wall time from the
call to the finished report (Ray's start included), and a check that both
gave the same rows (all columns but the timings).

    python benchmarks/backends.py                       # benchmarks/suites/backends.toml, 2 workers
    python benchmarks/backends.py --suite smoke --workers 2
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq
from robocover import bench
from robocover.bench.cells import TIMING_COLUMNS

HERE = Path(__file__).resolve().parent


def rows(out: Path) -> list[dict]:
    table = pq.read_table(out / "results.parquet").to_pylist()
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in table]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--suite", default=str(HERE / "suites" / "backends.toml"))
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    times, results = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for backend in ("local", "ray"):
            out = Path(tmp) / backend
            t = time.perf_counter()
            bench.run(args.suite, out=out, backend=backend, workers=args.workers, progress=False)
            times[backend] = time.perf_counter() - t
            meta = json.loads((out / "run.json").read_text())
            results[backend] = rows(out)
            print(
                f"{backend:>5}: {times[backend]:6.1f} s end to end, "
                f"{meta['wall_time_s']:6.1f} s playing {meta['played_cells']} cells",
                flush=True,
            )
    same = results["local"] == results["ray"]
    print(f"ray / local: {times['ray'] / times['local']:.3f}; rows identical: {same}")


if __name__ == "__main__":
    main()
