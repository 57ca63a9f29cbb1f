"""robocover bench: suites, cells, the saved rows, resume and Ctrl-C, the
report, and bad input. The Ray backend's test is in test_bench_ray.py."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pq = pytest.importorskip("pyarrow.parquet", reason="needs the bench extra")

from robocover import bench  # noqa: E402
from robocover.bench import cells as cells_mod  # noqa: E402
from robocover.bench.report import bootstrap_ci  # noqa: E402
from robocover.bench.suite import METRICS  # noqa: E402
from test_interrupts import sigint_default  # noqa: E402

CHECKPOINT = Path(__file__).resolve().parents[1] / "docs" / "training" / "checkpoint.pt"

TINY = """
seeds = 3
robots = [2]
sensors = [{sensor = "lidar", k = 2}]
scenarios = [{name = "random", map_size = 10, label = "small"}]
max_cycles = 40
metrics = ["steps_to_full", "cpr_at_25", "overlap_max", "latency_p50_ms"]

[[policies]]
policy = "greedy"

[[policies]]
policy = "random"

[[policies]]
policy = "mcts"
label = "mcts-20"
iterations = 20
"""


def suite_file(tmp_path, text=TINY, name="tiny.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def without_timings(row):
    return {k: v for k, v in row.items() if k not in cells_mod.TIMING_COLUMNS}


def row_files(out):
    # Rows being written are hidden temporaries (".KEY.json.XXXX.part.json").
    return [p for p in (out / "rows").glob("*.json") if not p.name.startswith(".")]


def saved_rows(out):
    return {p.stem: json.loads(p.read_text()) for p in row_files(out)}


def test_the_builtin_suites_load():
    assert {"smoke", "standard", "full", "scaling"} <= set(bench.builtin_suites())
    standard = bench.load_suite("standard")
    # ppo is left out without a checkpoint, and says so.
    assert [p.label for p in standard.policies] == [
        "random",
        "greedy",
        "sweep",
        "mcts-300",
        "mcts-300",
        "mcts-1200",
    ]
    assert any("ppo" in note for note in standard.notes)
    cells = cells_mod.make_cells(standard)
    # 5 scenarios x 4 sizes x 2 sensors x 10 seeds x 3 classic policies;
    # MCTS at 300 iterations on every LiDAR cell and on the footprint's
    # N = 3, at 1,200 on the LiDAR's N = 3.
    assert len(cells) == 5 * 4 * 2 * 10 * 3 + 5 * 4 * 10 + 5 * 10 + 5 * 10
    assert len({c.key for c in cells}) == len(cells)
    full = cells_mod.make_cells(bench.load_suite("full"))
    # MCTS on every cell, at 1,200 iterations on the LiDAR's.
    assert len(full) == 5 * 4 * 2 * 10 * 4 + 5 * 4 * 10
    assert {c.key for c in cells} < {c.key for c in full}
    with_ppo = bench.load_suite("standard", checkpoint=str(CHECKPOINT))
    assert [p.label for p in with_ppo.policies][-1] == "ppo"
    scaling = bench.load_suite("scaling")
    assert max(scaling.robots) == 32
    assert max(s.map_size for s in scaling.sources) == 100


SPLIT = """
seeds = 2
robots = [1, 2]
sensors = [{sensor = "lidar", k = 2}, {sensor = "footprint", k = 1}]
scenarios = [{name = "random", map_size = 10, label = "small"}]
max_cycles = 20
metrics = ["steps_to_full"]

[[policies]]
policy = "greedy"

[[policies]]
policy = "mcts"
label = "mcts-5"
iterations = 5
sensors = ["lidar"]

[[policies]]
policy = "mcts"
label = "mcts-5"
iterations = 5
sensors = ["footprint"]
robots = [1]
"""


def test_one_label_over_two_entries_is_one_column(tmp_path):
    suite = bench.load_suite(suite_file(tmp_path, SPLIT))
    cells = cells_mod.make_cells(suite)
    mcts = sorted({(c.sensor, c.n_robots) for c in cells if c.policy.label == "mcts-5"})
    assert mcts == [("footprint", 1), ("lidar", 1), ("lidar", 2)]
    assert len(cells) == 2 * 2 * 2 + 3 * 2
    out = bench.run(suite, out=tmp_path / "out", workers=1, progress=False)
    assert json.loads((out / "run.json").read_text())["order"]["policies"] == ["greedy", "mcts-5"]
    board = (out / "leaderboard.md").read_text()
    # Both sensors' tables have the one column; the footprint's has a dash at N = 2.
    assert board.count("| scenario | N | greedy | mcts-5 |") == 2
    footprint = board.split("## Steps to full coverage: footprint, k = 1")[1].split("###")[0]
    rows = [line for line in footprint.splitlines() if line.startswith("| small |")]
    assert not rows[0].endswith("| - |") and rows[1].endswith("| - |"), rows


def test_a_checkpoint_must_fit_its_team_sizes(tmp_path):
    text = TINY + '\n[[policies]]\npolicy = "ppo"\n'
    suite = bench.load_suite(suite_file(tmp_path, text), checkpoint=str(CHECKPOINT))
    with pytest.raises(robocover_error(), match=r"restrict it with robots = \[3\]"):
        cells_mod.load_payloads(cells_mod.make_cells(suite))


def robocover_error():
    import robocover

    return robocover.SuiteError


def test_a_run_writes_every_file(tmp_path):
    out = bench.run(suite_file(tmp_path), out=tmp_path / "out", workers=1, progress=False)
    meta = json.loads((out / "run.json").read_text())
    assert meta["played_cells"] == 9 and meta["robocover"] and meta["machine"]["cpus"]
    assert meta["suite"]["text"] == TINY and len(meta["cells"]) == 9
    table = pq.read_table(out / "results.parquet")
    assert table.num_rows == 9
    for metric in METRICS:
        assert metric in table.column_names
    rows = table.to_pylist()
    assert [r["key"] for r in rows] == meta["cells"]
    for r in rows:
        assert 0 < r["cpr_at_25"] <= 1 and r["steps"] <= 40
        assert len(r["cpr_curve"]) == r["steps"] + 1 and len(r["latency_ms"]) == r["steps"]
        assert r["cpr_curve"][min(25, r["steps"])] == r["cpr_at_25"]
        assert r["full"] == (r["steps_to_full"] is not None)
    csv_lines = (out / "results.csv").read_text().splitlines()
    assert len(csv_lines) == 10 and csv_lines[0].startswith("key,scenario,")
    board = (out / "leaderboard.md").read_text()
    assert "### small, N = 2, lidar (k = 2)" in board
    for label in ("greedy", "random", "mcts-20"):
        assert f"| {label} | " in board
    for name in ("cpr_lidar_k2.png", "latency.png", "steps_to_full.png"):
        assert (out / "plots" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The report is rebuilt from the saved rows alone, identically.
    (out / "leaderboard.md").unlink()
    (out / "results.parquet").unlink()
    bench.report(out)
    assert (out / "leaderboard.md").read_text() == board
    assert pq.read_table(out / "results.parquet").to_pylist() == rows


def test_a_row_does_not_depend_on_workers_or_order(tmp_path):
    path = suite_file(tmp_path)
    one = bench.run(path, out=tmp_path / "one", workers=1, progress=False)
    two = bench.run(path, out=tmp_path / "two", workers=2, progress=False)
    a, b = saved_rows(one), saved_rows(two)
    assert a.keys() == b.keys() and len(a) == 9
    # In this process, last cell first.
    suite = bench.load_suite(path)
    backwards = {c.key: cells_mod.play(c) for c in reversed(cells_mod.make_cells(suite))}
    for key, row in a.items():
        assert without_timings(row) == without_timings(b[key])
        assert without_timings(row) == without_timings(backwards[key])


def test_resume_plays_only_what_is_missing(tmp_path):
    path = suite_file(tmp_path)
    out = bench.run(path, out=tmp_path / "out", workers=1, progress=False)
    before = saved_rows(out)
    gone = sorted(before)[:4]
    for key in gone:
        (out / "rows" / f"{key}.json").unlink()
    with pytest.raises(bench_error(), match="pass --resume"):
        bench.run(path, out=out, workers=1, progress=False)
    bench.run(path, out=out, workers=1, resume=True, progress=False)
    meta = json.loads((out / "run.json").read_text())
    assert meta["played_cells"] == 4 and meta["resumed_cells"] == 5
    after = saved_rows(out)
    assert {k: without_timings(v) for k, v in after.items()} == {
        k: without_timings(v) for k, v in before.items()
    }


def bench_error():
    import robocover

    return robocover.BenchError


SLOW = """
seeds = 8
robots = [2]
sensors = [{sensor = "lidar", k = 2}]
scenarios = [{name = "random", map_size = 10, label = "small"}]
max_cycles = 40
metrics = ["steps_to_full"]

[[policies]]
policy = "mcts"
iterations = 500
"""


def test_ctrl_c_keeps_every_finished_cell(tmp_path):
    # Cells of a few tenths of a second each: Ctrl-C lands mid-run.
    path = suite_file(tmp_path, SLOW)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "robocover.cli", "bench", str(path), "--out", str(out)]
    proc = subprocess.Popen(
        [*cmd, "--workers", "1", "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        preexec_fn=sigint_default,
    )
    try:
        # Wait for a few saved cells, however long the machine takes.
        while len(row_files(out)) < 3:
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, err.decode()
    rows = saved_rows(out)
    assert 3 <= len(rows) < 8
    assert not [p for p in out.rglob("*") if ".part" in p.name]
    assert not (out / "results.parquet").exists()
    # The interrupted run goes on where it stopped.
    done = subprocess.run([*cmd, "--resume", "--workers", "1", "--quiet"], capture_output=True)
    assert done.returncode == 0, done.stderr.decode()
    meta = json.loads((out / "run.json").read_text())
    assert meta["played_cells"] == 8 - len(rows)
    assert pq.read_table(out / "results.parquet").num_rows == 8


#: Cells that play for minutes: a worker is mid-cell whenever the run stops.
ENDLESS = """
seeds = 4
robots = [3]
sensors = [{sensor = "lidar", k = 2}]
scenarios = [{name = "random", map_size = 16, label = "small"}]
max_cycles = 200
metrics = ["steps_to_full"]

[[policies]]
policy = "mcts"
iterations = 200000

[[policies]]
policy = "ppo"
"""


def group_members(pgid):
    """Command lines of the live processes in process group ``pgid`` (/proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            cmdline = (stat.parent / "cmdline").read_bytes()
        except OSError:
            continue
        # After the name: state, ppid, pgrp; a zombie has exited.
        if int(fields[2]) == pgid and fields[0] != "Z":
            out.append(cmdline.replace(b"\0", b" ").decode(errors="replace")[:120])
    return out


def test_sigterm_stops_the_workers_too(tmp_path):
    # timeout(1) and job schedulers send SIGTERM to the command alone: its
    # pool's workers must stop with it, not play their cells on for minutes.
    path = suite_file(tmp_path, ENDLESS)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "robocover.cli", "bench", str(path), "--out", str(out)]
    proc = subprocess.Popen(
        # The checkpoint makes the workers' payload larger than a pipe's buffer.
        [*cmd, "--workers", "2", "--quiet", "--checkpoint", str(CHECKPOINT)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        # Both workers are up (the group also holds the resource tracker).
        deadline = time.monotonic() + 120
        while sum("spawn_main" in m for m in group_members(proc.pid)) < 2:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, group_members(proc.pid)
            time.sleep(0.1)
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 128 + signal.SIGTERM, err.decode()
        deadline = time.monotonic() + 20
        while group_members(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not group_members(proc.pid)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert not row_files(out)
    assert not [p for p in out.rglob("*") if ".part" in p.name]


def test_bootstrap_intervals():
    assert bootstrap_ci([5, 5, 5]) == (5.0, 5.0, 5.0)
    mean, lo, hi = bootstrap_ci([1, 2, 3, 4, 10])
    assert mean == 4.0 and 1 <= lo < mean < hi <= 10
    assert bootstrap_ci([1, 2, 3, 4, 10]) == (mean, lo, hi)


BAD_SUITES = [
    ('[[policies]]\npolicy = "best"\n', "unknown policy 'best'"),
    ('scenarios = ["moon"]\n', "unknown scenario 'moon'"),
    ('metrics = ["speed"]\n', "unknown metric 'speed'"),
    ('[[policies]]\npolicy = "mcts"\nlabel = "x"\ntime_limit = 1.0\n', "time_limit"),
    ("seeds = [1, 1]\n", "seeds lists a seed twice"),
    (
        '[[policies]]\npolicy = "mcts"\nlabel = "mcts-20"\niterations = 40\n',
        "two policies are labelled 'mcts-20' with different settings",
    ),
    (
        '[[policies]]\npolicy = "mcts"\nlabel = "mcts-20"\niterations = 20\n',
        "policy 'mcts-20' is listed twice for the same team size and sensor",
    ),
]


def replace_key(text, extra):
    """TINY with the keys of ``extra`` replaced (TOML refuses a key twice)."""
    lines = TINY.splitlines()
    key = extra.split("=")[0].strip()
    if key.startswith("[[policies]]"):
        return TINY + "\n" + extra
    # Top-level keys go first: after a [[policies]] header they would be the
    # last policy's.
    return extra + "\n".join(line for line in lines if not line.startswith(key + " "))


def bench_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "robocover.cli", "bench", *map(str, args), "--quiet"],
        capture_output=True,
        text=True,
    )


def one_line_exit_2(proc, message):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr, lines


@pytest.mark.parametrize(("extra", "message"), BAD_SUITES)
def test_bad_suites_are_one_line(tmp_path, extra, message):
    path = suite_file(tmp_path, replace_key(TINY, extra))
    out = tmp_path / "out"
    one_line_exit_2(bench_cli(path, "--out", out), message)
    assert not out.exists()


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    bad = suite_file(tmp_path, "seeds = 3\nrobots = [2]]\n", "bad.toml")
    proc = bench_cli(bad, "--out", tmp_path / "o")
    one_line_exit_2(proc, "malformed TOML")
    assert "line 2" in proc.stderr
    one_line_exit_2(bench_cli("nosuch"), "no suite 'nosuch'")
    path = suite_file(tmp_path)
    a_file = tmp_path / "file"
    a_file.write_text("")
    one_line_exit_2(bench_cli(path, "--out", a_file), "exists and is not a folder")
    one_line_exit_2(bench_cli(path, "--out", "/proc/robocover-bench"), "cannot make the folder")
    # Port 9 (discard) on the loopback: nothing listens there.
    out = tmp_path / "ray"
    proc = bench_cli(path, "--out", out, "--backend", "ray", "--address", "127.0.0.1:9")
    one_line_exit_2(proc, "cannot reach the Ray cluster at 127.0.0.1:9")
    assert not out.exists()
    one_line_exit_2(bench_cli("report", tmp_path), "no run.json")
    # A cell that cannot start (64 robots in a 10 m hall's start strip) is
    # named; the run stops there.
    crowded = suite_file(tmp_path, replace_key(TINY, "robots = [64]\n"), "crowded.toml")
    proc = bench_cli(crowded, "--out", tmp_path / "crowded", "--workers", "1")
    one_line_exit_2(proc, "(small, N = 64, lidar k = 2, greedy, seed 0) failed: StartError")
    # argparse's own errors come after its usage lines, as for every command.
    proc = bench_cli(path, "--workers", "0")
    assert proc.returncode == 2 and "--workers: must be at least 1" in proc.stderr.splitlines()[-1]


def test_the_cli_runs_and_reports(tmp_path):
    path = suite_file(tmp_path)
    out = tmp_path / "out"
    proc = bench_cli(path, "--out", out, "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    assert "leaderboard.md" in proc.stdout
    report = bench_cli("report", out)
    assert report.returncode == 0, report.stderr
    assert str(out / "leaderboard.md") in report.stdout


def test_a_suite_reads_a_folder_of_map_files(tmp_path):
    maps = tmp_path / "maps"
    maps.mkdir()
    rows = ["@" * 20] + ["@" + "." * 18 + "@"] * 14 + ["@" * 20]
    for name in ("a", "b"):
        (maps / f"{name}.map").write_text(
            "type octile\nheight 16\nwidth 20\nmap\n" + "\n".join(rows) + "\n"
        )
    (maps / "notes.txt").write_text("not a map")
    text = TINY.replace(
        'scenarios = [{name = "random", map_size = 10, label = "small"}]', 'maps = ["maps"]'
    )
    suite = bench.load_suite(suite_file(tmp_path, text))
    assert [s.label for s in suite.sources] == ["a", "b"]
    out = bench.run(suite, out=tmp_path / "out", workers=1, progress=False)
    table = pq.read_table(out / "results.parquet").to_pylist()
    assert {r["scenario"] for r in table} == {"a", "b"} and len(table) == 18
    # Identical maps, identical seeds: identical episodes.
    by = {(r["scenario"], r["policy"], r["seed"]): r["steps"] for r in table}
    assert all(by[("a", p, s)] == by[("b", p, s)] for _, p, s in by)
