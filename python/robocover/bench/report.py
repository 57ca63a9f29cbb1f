"""What a run's rows become: ``results.parquet`` (one row per episode) with
``results.csv`` beside it, ``leaderboard.md`` (means and 95 % bootstrap
intervals over seeds) and the plots. All of it is rebuilt from the saved
rows alone (``robocover bench report DIR``)."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .store import write_atomic
from .suite import METRICS

#: Resamples of the bootstrap behind every interval; a fixed generator, so
#: that the same rows give the same report.
BOOTSTRAP = 10_000
BAND_BOOTSTRAP = 1_000
CONFIDENCE = 0.95

_F, _I, _S, _B, _L = "float64", "int64", "string", "bool", "list"
#: Every column of a row and its type; the Parquet schema follows it.
COLUMNS: list[tuple[str, str]] = [
    ("key", _S),
    ("scenario", _S),
    ("scenario_name", _S),
    ("map_size", _F),
    ("map_file", _S),
    ("map_sha256", _S),
    ("n_robots", _I),
    ("sensor", _S),
    ("k", _I),
    ("policy", _S),
    ("policy_kind", _S),
    ("policy_params", _S),
    ("seed", _I),
    ("max_cycles", _I),
    ("steps", _I),
    ("full", _B),
    ("steps_to_full", _I),
    ("cpr", _F),
    ("coverage_k1", _F),
    ("overlap_max", _F),
    ("makespan", _F),
    ("path_length", _L),
    ("path_length_max", _F),
    ("path_length_mean", _F),
    ("contacts", _I),
    ("masked_actions", _I),
    ("coverable_cells", _I),
    ("covered_cells", _I),
    ("cell_size", _F),
    ("lb1", _F),
    ("makespan_lb1", _F),
    ("cpr_at_25", _F),
    ("cpr_at_50", _F),
    ("cpr_at_100", _F),
    ("decisions", _I),
    ("latency_p50_ms", _F),
    ("latency_p90_ms", _F),
    ("latency_p99_ms", _F),
    ("latency_max_ms", _F),
    ("setup_s", _F),
    ("wall_time_s", _F),
    ("version", _S),
    ("cpr_curve", _L),
    ("latency_ms", _L),
]
#: Per-step series: in the Parquet file, not in the CSV (thousands of
#: numbers a row).
SERIES = ("cpr_curve", "latency_ms")


def write_results(out: Path, rows: list[dict[str, Any]]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    types = {
        _F: pa.float64(),
        _I: pa.int64(),
        _S: pa.string(),
        _B: pa.bool_(),
        _L: pa.list_(pa.float64()),
    }
    schema = pa.schema([(name, types[kind]) for name, kind in COLUMNS])
    table = pa.Table.from_pylist([{c: r.get(c) for c, _ in COLUMNS} for r in rows], schema)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    write_atomic(out / "results.parquet", sink.getvalue().to_pybytes())
    text = io.StringIO()
    names = [c for c, _ in COLUMNS if c not in SERIES]
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(names)
    for r in rows:
        writer.writerow(
            json.dumps(r[c]) if c == "path_length" else ("" if r.get(c) is None else r[c])
            for c in names
        )
    write_atomic(out / "results.csv", text.getvalue().encode())


def bootstrap_ci(values: Sequence[float], resamples: int = BOOTSTRAP) -> tuple[float, float, float]:
    """Mean and the percentile bootstrap interval over ``values`` (one per
    seed): resampling seeds with replacement."""
    a = np.asarray(values, dtype=float)
    if len(a) == 1:
        return float(a[0]), float(a[0]), float(a[0])
    rng = np.random.default_rng(0)
    means = a[rng.integers(0, len(a), (resamples, len(a)))].mean(axis=1)
    tail = 100 * (1 - CONFIDENCE) / 2
    lo, hi = np.percentile(means, [tail, 100 - tail])
    return float(a.mean()), float(lo), float(hi)


def episode_value(row: dict[str, Any], metric: str) -> float | None:
    """The number one episode contributes to a metric's mean. An episode
    that never reached full coverage counts as its whole length in
    steps_to_full (a lower bound; the leaderboard says how many did)."""
    if metric == "steps_to_full":
        return row["steps_to_full"] if row["full"] else row["steps"]
    return row.get(metric)


_DIGITS = {"steps_to_full": 1, "makespan_lb1": 2, "overlap_max": 3, "cpr": 3, "coverage_k1": 3}


def _fmt(metric: str, values: list[float]) -> str:
    if not values:
        return "-"
    mean, lo, hi = bootstrap_ci(values)
    if metric.startswith("latency"):
        # From microseconds (greedy) to tenths of a second (MCTS): three
        # significant digits.
        return f"{mean:.3g} [{lo:.3g}, {hi:.3g}]"
    digits = _DIGITS.get(metric, 3 if metric.startswith("cpr_at") else 2)
    return f"{mean:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def groups(rows: list[dict[str, Any]]) -> dict[tuple, list[dict[str, Any]]]:
    out: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        out.setdefault((r["sensor"], r["k"], r["scenario"], r["n_robots"], r["policy"]), []).append(
            r
        )
    return out


def leaderboard(rows: list[dict[str, Any]], order: dict[str, Any], title: str) -> str:
    """Markdown: an overview of steps to full coverage per sensor (scenario
    and team size by policy), then one table per sensor, scenario and team
    size with every metric the suite names."""
    by = groups(rows)
    policies = order["policies"]
    metrics = order["metrics"]
    lines = [
        f"# {title}",
        "",
        "Mean over seeds [95 % bootstrap interval over seeds, 10,000 resamples]. Steps to full "
        "coverage count an episode that never got there as its whole length (a lower bound); "
        "(n/m) after a value: n of m episodes reached full coverage. makespan / LB1: the "
        "longest robot path at full coverage over LB1 = coverable cells x cell size / N "
        "(footprint sensor, finished episodes). Latency: wall time of one decision (act).",
        "",
    ]
    for sensor, k in order["sensors"]:
        present = [p for p in policies if any(key[:2] == (sensor, k) and key[4] == p for key in by)]
        if not present:
            continue
        lines += [f"## Steps to full coverage: {sensor}, k = {k}", ""]
        lines.append("| scenario | N | " + " | ".join(present) + " |")
        lines.append("|---|---|" + "---|" * len(present))
        for scenario in order["scenarios"]:
            for n in order["robots"]:
                cells = []
                for p in present:
                    runs = by.get((sensor, k, scenario, n, p), [])
                    cells.append(_steps_cell(runs))
                if any(c != "-" for c in cells):
                    lines.append(f"| {scenario} | {n} | " + " | ".join(cells) + " |")
        lines.append("")
    for sensor, k in order["sensors"]:
        for scenario in order["scenarios"]:
            for n in order["robots"]:
                present = [p for p in policies if (sensor, k, scenario, n, p) in by]
                if not present:
                    continue
                shown = [m for m in metrics if not (m == "makespan_lb1" and sensor != "footprint")]
                lines += [f"### {scenario}, N = {n}, {sensor} (k = {k})", ""]
                lines.append("| policy | full | " + " | ".join(METRICS[m] for m in shown) + " |")
                lines.append("|---|---|" + "---|" * len(shown))
                for p in present:
                    runs = by[(sensor, k, scenario, n, p)]
                    full = sum(r["full"] for r in runs)
                    cells = []
                    for m in shown:
                        vals = [episode_value(r, m) for r in runs]
                        cells.append(_fmt(m, [v for v in vals if v is not None]))
                    lines.append(f"| {p} | {full}/{len(runs)} | " + " | ".join(cells) + " |")
                lines.append("")
    return "\n".join(lines)


def _steps_cell(runs: list[dict[str, Any]]) -> str:
    if not runs:
        return "-"
    mean, lo, hi = bootstrap_ci([episode_value(r, "steps_to_full") for r in runs])
    full = sum(r["full"] for r in runs)
    text = f"{mean:.1f} [{lo:.1f}, {hi:.1f}]"
    return text if full == len(runs) else f"{text} ({full}/{len(runs)})"


def _colours(policies: list[str]) -> dict[str, Any]:
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    return {p: cmap(i % 10) for i, p in enumerate(policies)}


def _save(fig, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    write_atomic(path, buf.getvalue())
    return path


def plot_cpr(rows, order, path: Path, sensor: str, k: int) -> Path | None:
    """CPR against steps: one panel per scenario (columns) and team size
    (rows), one line per policy, its mean over seeds with a 95 % bootstrap
    band (each episode's curve held at its last value once it ended)."""
    import matplotlib.pyplot as plt

    by = groups(rows)
    scen = [s for s in order["scenarios"] if any(g[:3] == (sensor, k, s) for g in by)]
    sizes = [n for n in order["robots"] if any(g[:2] == (sensor, k) and g[3] == n for g in by)]
    if not scen:
        return None
    colours = _colours(order["policies"])
    fig, axes = plt.subplots(
        len(sizes), len(scen), figsize=(3.2 * len(scen), 2.6 * len(sizes)), squeeze=False
    )
    rng = np.random.default_rng(0)
    for i, n in enumerate(sizes):
        for j, s in enumerate(scen):
            ax = axes[i][j]
            for p in order["policies"]:
                runs = by.get((sensor, k, s, n, p))
                if not runs:
                    continue
                length = max(len(r["cpr_curve"]) for r in runs)
                curves = np.array(
                    [
                        np.pad(r["cpr_curve"], (0, length - len(r["cpr_curve"])), "edge")
                        for r in runs
                    ]
                )
                mean = curves.mean(axis=0)
                t = np.arange(length)
                ax.plot(t, mean, color=colours[p], label=p, linewidth=1.2)
                if len(runs) > 1:
                    idx = rng.integers(0, len(runs), (BAND_BOOTSTRAP, len(runs)))
                    boot = curves[idx].mean(axis=1)
                    lo, hi = np.percentile(boot, [2.5, 97.5], axis=0)
                    ax.fill_between(t, lo, hi, color=colours[p], alpha=0.2, linewidth=0)
            ax.set_ylim(0, 1.02)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(s)
            if j == 0:
                ax.set_ylabel(f"N = {n}\nCPR")
            if i == len(sizes) - 1:
                ax.set_xlabel("step")
    # Every policy once, from whichever panel has it (some play only some
    # team sizes).
    legend: dict[str, Any] = {}
    for ax in axes.flat:
        for h, label in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(label, h)
    fig.legend(legend.values(), legend.keys(), loc="lower center", ncol=len(legend), frameon=False)
    fig.suptitle(f"CPR over time, {sensor} (k = {k}): mean and 95 % band over seeds")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    saved = _save(fig, path)
    plt.close(fig)
    return saved


def plot_latency(rows, order, path: Path) -> Path | None:
    """Decision latency per policy, one panel per team size: every decision
    of every episode (scenarios and sensors pooled), boxes at the quartiles,
    whiskers at the 1st and 99th percentiles, log scale."""
    import matplotlib.pyplot as plt

    sizes = [n for n in order["robots"] if any(r["n_robots"] == n for r in rows)]
    if not sizes:
        return None
    colours = _colours(order["policies"])
    fig, axes = plt.subplots(1, len(sizes), figsize=(3.4 * len(sizes), 3.4), squeeze=False)
    for ax, n in zip(axes[0], sizes):
        data, names = [], []
        for p in order["policies"]:
            lat = [
                x for r in rows if r["n_robots"] == n and r["policy"] == p for x in r["latency_ms"]
            ]
            if lat:
                data.append(np.maximum(lat, 1e-3))
                names.append(p)
        if not data:
            continue
        box = ax.boxplot(data, whis=(1, 99), showfliers=False, patch_artist=True)
        for patch, p in zip(box["boxes"], names):
            patch.set_facecolor(colours[p])
            patch.set_alpha(0.6)
        ax.set_xticks(range(1, len(names) + 1), names, rotation=30, ha="right")
        ax.set_yscale("log")
        ax.set_title(f"N = {n}")
        ax.grid(alpha=0.3, axis="y")
    axes[0][0].set_ylabel("decision latency (ms)")
    fig.suptitle("Decision latency (1st-99th percentile whiskers)")
    fig.tight_layout()
    saved = _save(fig, path)
    plt.close(fig)
    return saved


def plot_steps(rows, order, path: Path) -> Path | None:
    """Box plots of steps to full coverage (an unfinished episode: its
    length): one panel per sensor (rows) and scenario (columns), team sizes
    along x, one box per policy."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    by = groups(rows)
    sensors = [tuple(s) for s in order["sensors"] if any(g[:2] == tuple(s) for g in by)]
    scen = [s for s in order["scenarios"] if any(g[2] == s for g in by)]
    if not sensors:
        return None
    colours = _colours(order["policies"])
    policies = order["policies"]
    fig, axes = plt.subplots(
        len(sensors), len(scen), figsize=(3.6 * len(scen), 3.0 * len(sensors)), squeeze=False
    )
    width = 0.8 / len(policies)
    for i, (sensor, k) in enumerate(sensors):
        for j, s in enumerate(scen):
            ax = axes[i][j]
            sizes = order["robots"]
            for pi, p in enumerate(policies):
                data, pos = [], []
                for ni, n in enumerate(sizes):
                    runs = by.get((sensor, k, s, n, p))
                    if runs:
                        data.append([episode_value(r, "steps_to_full") for r in runs])
                        pos.append(ni + (pi - (len(policies) - 1) / 2) * width)
                if not data:
                    continue
                box = ax.boxplot(
                    data,
                    positions=pos,
                    widths=width * 0.9,
                    patch_artist=True,
                    showfliers=True,
                    flierprops={"markersize": 2},
                )
                for patch in box["boxes"]:
                    patch.set_facecolor(colours[p])
                    patch.set_alpha(0.7)
            ax.set_xticks(range(len(sizes)), [f"N={n}" for n in sizes])
            ax.set_ylim(bottom=0)
            ax.grid(alpha=0.3, axis="y")
            if i == 0:
                ax.set_title(s)
            if j == 0:
                ax.set_ylabel(f"{sensor} (k = {k})\nsteps to full coverage")
    handles = [Patch(facecolor=colours[p], alpha=0.7, label=p) for p in policies]
    fig.legend(handles=handles, loc="lower center", ncol=len(policies), frameon=False)
    fig.suptitle("Steps to full coverage over seeds (an unfinished episode: its length)")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    saved = _save(fig, path)
    plt.close(fig)
    return saved


def build_report(
    out: Path, rows: list[dict[str, Any]], order: dict[str, Any], title: str
) -> list[Path]:
    """Every report file of ``rows`` into ``out``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    write_results(out, rows)
    written = [out / "results.parquet", out / "results.csv"]
    board = out / "leaderboard.md"
    write_atomic(board, (leaderboard(rows, order, title) + "\n").encode())
    written.append(board)
    plots = out / "plots"
    plots.mkdir(exist_ok=True)
    for sensor, k in order["sensors"]:
        p = plot_cpr(rows, order, plots / f"cpr_{sensor}_k{k}.png", sensor, k)
        if p:
            written.append(p)
    for p in (
        plot_latency(rows, order, plots / "latency.png"),
        plot_steps(rows, order, plots / "steps_to_full.png"),
    ):
        if p:
            written.append(p)
    return written
