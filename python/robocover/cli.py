"""The ``robocover`` command: ``demo``, ``run``, ``render``, ``scenarios`` and ``bench``."""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import _core
from .errors import RobocoverError
from .files import new_output_folder
from .parallel import CoverageEnv, parallel_env
from .policies import POLICIES, make_policy, plan_line
from .record import VIDEO_KINDS, Recorder, Run, captions, mp4_available, replay, write_video
from .summary import extent_of, summary_figure

FPS = 5
#: Samples per second of bags and live streams unless --rate says otherwise.
RATE_HZ = 2.0


def episode(
    env: CoverageEnv,
    policy: Any,
    seed: int,
    quiet: bool,
    record: bool = True,
) -> tuple[dict, Recorder]:
    """Runs one episode; returns its metrics and recording."""
    env.reset(seed=seed)
    rec = Recorder(env, frames=record)
    limit = env.max_cycles
    live = sys.stdout.isatty()
    width = 30
    latency: list[float] = []
    t0 = time.perf_counter()
    for t in range(1, limit + 1):
        actions = policy.act(env)
        stats = getattr(policy, "last_stats", None)
        if stats and stats.get("phase") != "cleanup":
            latency.append(stats["wall_ms"])
        line = plan_line(policy)
        env.step(actions)
        rec.step(actions, line)
        last = not env.agents or t == limit
        if quiet or not (last or (t % 5 == 0 if live else t % 50 == 0)):
            if not env.agents:
                break
            continue
        # The bar fills with coverage; the step count runs against the budget.
        done = int(width * rec.cpr[-1])
        plan = f"  plan {latency[-1]:5.1f} ms" if latency else ""
        bar = "#" * done + "." * (width - done)
        line = f"  [{bar}] step {t:4d}/{limit}  CPR {100 * rec.cpr[-1]:5.1f} %{plan}"
        # A terminal gets one line redrawn in place, a log one line per report.
        print(f"\r{line}" if live else line, end="\n" if last or not live else "", flush=True)
        if not env.agents:
            break
    metrics = env.metrics()
    metrics["wall_time_s"] = time.perf_counter() - t0
    metrics["cpr_curve"] = rec.cpr
    metrics["plan_latency_ms"] = percentiles(latency)
    return metrics, rec


def percentiles(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    import numpy as np

    return {"p50": float(np.percentile(values, 50)), "p99": float(np.percentile(values, 99))}


def table(metrics: dict[str, Any], k: int) -> str:
    full = metrics["steps_to_full"]
    lat = metrics.get("plan_latency_ms")
    rows = [
        (f"steps to 100 % (k = {k})", "not reached" if full is None else str(full)),
        (f"CPR at k = {k}", f"{100 * metrics['cpr']:.1f} %"),
        *([("CPR at k = 1", f"{100 * metrics['coverage_k1']:.1f} %")] if k != 1 else []),
        ("overlap_max", f"{metrics['overlap_max']:.3f}"),
        ("path length per robot", ", ".join(f"{p:.1f} m" for p in metrics["path_length"])),
        ("contacts", str(metrics["contacts"])),
        (
            "planning latency p50 / p99",
            "-" if lat is None else f"{lat['p50']:.1f} / {lat['p99']:.1f} ms",
        ),
        ("steps run", str(metrics["steps"])),
        ("wall time", f"{metrics['wall_time_s']:.2f} s"),
    ]
    w = max(len(name) for name, _ in rows)
    return "\n".join(f"  {name:<{w}}  {value}" for name, value in rows)


def check_video(kind: str) -> None:
    """Refuses a video kind that cannot be written here, before any work."""
    if kind == "mp4" and not mp4_available():
        raise RobocoverError(
            "--video mp4 needs imageio-ffmpeg: pip install 'robocover[mp4]', or use --video gif"
        )


def video_path(out: Path, kind: str) -> Path | None:
    return None if kind == "none" else out / f"coverage.{kind}"


def robots(n: int) -> str:
    return f"{n} robot{'' if n == 1 else 's'}"


def env_args_of(args: argparse.Namespace) -> dict[str, Any]:
    """The env's arguments from the episode options."""
    if args.k is None:
        args.k = 2 if args.sensor == "lidar" else 1
    return {
        "scenario": args.scenario,
        "n_robots": args.robots,
        "map": args.map,
        "max_cycles": args.steps,
        "sensor": args.sensor,
        "k": args.k,
        "action_set": args.action_set,
    }


def policy_of(args: argparse.Namespace) -> Any:
    return make_policy(
        args.policy, seed=args.seed, iterations=args.iterations, time_limit=args.time_limit
    )


def cmd_run(args: argparse.Namespace) -> int:
    check_video(args.video)
    with new_output_folder(args.out) as out:
        return run_into(out, args)


def run_into(out: Path, args: argparse.Namespace) -> int:
    bag = None if args.bag is None else Path(args.bag)
    if bag is not None:
        from .ros.bag import BagInBackground, check_writable
        from .ros.timeline import check_start, period_ns

        # Checked before the run, not when its bag is written after it.
        period_ns(args.rate)
        check_start(args.start_time)
        check_writable(bag)
    env_args = env_args_of(args)
    env = parallel_env(**env_args)
    source = args.map if args.map else args.scenario
    print(
        f"robocover: {args.policy} policy, {robots(len(env.possible_agents))}, {source}, "
        f"seed {args.seed}"
    )
    policy = policy_of(args)
    metrics, rec = episode(env, policy, args.seed, args.quiet)
    metrics.update(
        policy=args.policy,
        scenario=None if args.map else args.scenario,
        map=args.map,
        seed=args.seed,
    )
    print(table(metrics, args.k))
    env_meta = {**env_args, "map": str(Path(args.map).resolve()) if args.map else None}
    rec.save(out, {"env": env_meta, "seed": args.seed, "policy": args.policy})
    save_metrics(out, metrics)
    written = [out / "metrics.json", out / "episode.npz", out / "run.json"]
    if bag is None:
        written += draw_run(out, args, env, env_args, source, rec)
    else:
        # The bag is the saved run replayed in another process, on another
        # core while this one draws. (Started with the run, its imports
        # would slow the search more than they save here.)
        with BagInBackground(out, bag, args.rate, args.start_time) as writer:
            written += draw_run(out, args, env, env_args, source, rec)
            metrics["bag_messages"] = writer.result()
        save_metrics(out, metrics)
        written.append(bag)
    print("  wrote " + ", ".join(str(p) for p in written))
    return 0


def save_metrics(out: Path, metrics: dict[str, Any]) -> None:
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")


def draw_run(
    out: Path,
    args: argparse.Namespace,
    env: CoverageEnv,
    env_args: dict[str, Any],
    source: str,
    rec: Recorder,
) -> list[Path]:
    """The run's video and summary figure (beside a greedy run's curve)."""
    drawn = []
    video = video_path(out, args.video)
    if video is not None:
        drawn.append(write_video(rec.frames, video, FPS, captions(rec.cpr, args.k)))
    curves = {args.policy: rec.cpr}
    if args.compare and args.policy != "greedy":
        greedy, _ = episode(
            parallel_env(**env_args), make_policy("greedy"), args.seed, quiet=True, record=False
        )
        curves["greedy"] = greedy["cpr_curve"]
    title = f"{source}: {robots(len(env.possible_agents))}, {args.policy}, seed {args.seed}"
    import numpy as np

    drawn.append(
        summary_figure(
            rec.frames[-1],
            np.stack(rec.poses),
            extent_of(env),
            curves,
            args.k,
            title,
            out / "summary.png",
        )
    )
    return drawn


def cmd_record(args: argparse.Namespace) -> int:
    from .ros.bag import record_run
    from .ros.timeline import check_start

    done = record_run(Path(args.run_dir), Path(args.bag), args.rate, check_start(args.start_time))
    plans = ", with MCTS plans" if done.plans else ""
    print(
        f"robocover: replayed {done.steps} steps{plans}; wrote {done.messages} messages "
        f"on {done.topics} topics at {args.rate:g} Hz to {args.bag}"
    )
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    import threading

    from .ros.live import live_topics, play
    from .ros.serve import LAYOUT, LiveServer

    env_args = env_args_of(args)
    make_env = lambda: parallel_env(**env_args)  # noqa: E731
    policy = policy_of(args)
    server = LiveServer(live_topics(make_env, policy), args.host, args.port)
    print(
        f"robocover: serving {args.policy} episodes on {server.url} at {args.rate:g} Hz, "
        f"{'unpaced' if args.speed == 0 else f'{args.speed:g}x real time'}; Ctrl-C stops\n"
        f"  Foxglove: Open connection > Foxglove WebSocket > {server.url}; "
        f"layout: {LAYOUT}",
        flush=True,
    )
    stop = threading.Event()
    try:
        done = play(
            make_env,
            policy,
            args.seed,
            args.episodes,
            args.rate,
            args.speed,
            server.publish,
            stop,
        )
    except KeyboardInterrupt:
        stop.set()
        done = None
    finally:
        server.stop()
    if done is not None:
        print(f"robocover: served {done} episodes")
    return 0


def cmd_ros(args: argparse.Namespace) -> int:
    from .ros.node import import_rclpy, run

    import_rclpy()
    env_args = env_args_of(args)
    print(
        f"robocover: publishing {args.policy} episodes on ROS 2 at {args.rate:g} Hz; Ctrl-C stops"
    )
    try:
        run(
            lambda: parallel_env(**env_args),
            policy_of(args),
            args.seed,
            args.episodes,
            args.rate,
            args.speed,
        )
    except KeyboardInterrupt:
        pass
    return 0


def render_kind(args: argparse.Namespace) -> str:
    """The video kind ``render`` writes: --out's suffix, or --video (gif
    by default); refused where they disagree or it cannot be written."""
    kind = args.video
    if args.out is not None:
        suffix = Path(args.out).suffix.lower().lstrip(".")
        if suffix not in ("gif", "mp4"):
            raise RobocoverError(f"--out {args.out}: a video path ends in .gif or .mp4")
        if kind not in (None, suffix):
            raise RobocoverError(
                f"--out {args.out} does not end in .{kind}; drop --video or rename it"
            )
        kind = suffix
    kind = kind or "gif"
    if kind == "mp4" and args.style == "matplotlib" and not args.run_dir.endswith(".mcap"):
        from matplotlib import animation

        if not animation.writers.is_available("ffmpeg"):
            raise RobocoverError("an MP4 animation needs the ffmpeg program; use --video gif")
    else:
        check_video(kind)
    return kind


def cmd_render(args: argparse.Namespace) -> int:
    kind = render_kind(args)
    if args.run_dir.endswith(".mcap"):
        return render_bag(args, kind)
    run = Run(Path(args.run_dir), trust=args.trust)
    k = run.meta["env"].get("k", 2)
    if args.style == "matplotlib":
        from .animation import animate

        path = Path(args.out) if args.out else run.dir / f"animation.{kind}"
        animate(run.episode, path, args.fps, k=k)
        print(f"robocover: drew {path}")
        return 0
    rec = replay(run)
    video = Path(args.out) if args.out else run.dir / f"coverage.{kind}"
    write_video(rec.frames, video, args.fps, captions(rec.cpr, k))
    print(f"robocover: replayed {len(rec.actions)} steps, wrote {video}")
    return 0


def render_bag(args: argparse.Namespace, kind: str) -> int:
    from .ros.render import render_bag as draw

    bag = Path(args.run_dir)
    out = Path(args.out) if args.out else bag.with_suffix(f".{kind}")
    path, frames = draw(bag, out, args.fps)
    print(f"robocover: drew {frames} frames from {bag}'s messages, wrote {path}")
    return 0


def cmd_scenarios(args: argparse.Namespace) -> int:
    header = (
        f"  {'name':<10} {'size':>13} {'robots':>6} {'coverable':>10} {'max steps':>9}  description"
    )
    print(header)
    notes = "  (coverable area and step budget for the default team; the random hall's at seed 0)"
    for name in _core.scenario_names():
        info = _core.scenario_info(name)
        core = _core.CoreEnv(scenario=name, seed=0)
        m = core.map
        area = core.metrics()["coverable_cells"] * m.resolution**2
        print(
            f"  {name:<10} {m.width:>5.1f} x {m.height:<5.1f}m {info['default_robots']:>6} "
            f"{area:>8.1f} m2 {core.max_cycles:>9}  {info['description']}"
        )
    print(notes)
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    # Imported here: the bench's dependencies (pyarrow, tqdm, ray) are an
    # extra the other commands do not need.
    try:
        from . import bench
    except ImportError as err:
        raise RobocoverError(
            f"robocover bench needs {err.name}: pip install 'robocover[bench]'"
        ) from None
    if args.suite == "report":
        if args.dir is None:
            raise RobocoverError(
                "bench report needs the folder of a run: robocover bench report DIR"
            )
        written = bench.report(args.dir)
    else:
        if args.dir is not None:
            raise RobocoverError(f"unexpected argument {args.dir!r} after the suite")
        out = bench.run(
            args.suite,
            out=args.out,
            backend=args.backend,
            workers=args.workers,
            resume=args.resume,
            address=args.address,
            checkpoint=args.checkpoint,
            progress=not args.quiet,
        )
        written = sorted(out.iterdir())
        written = [p for p in written if p.name != "rows"]
    print("robocover bench: wrote " + ", ".join(str(p) for p in written))
    return 0


def whole_number(text: str, low: int) -> int:
    """A whole number of at least ``low``."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"must be at least {low}, got {value}")
    return value


def positive_int(text: str) -> int:
    return whole_number(text, 1)


def nonnegative_int(text: str) -> int:
    return whole_number(text, 0)


def number(text: str, low: float, low_open: bool) -> float:
    """A finite number of at least ``low`` (above it when ``low_open``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value) or value < low or (low_open and value == low):
        bound = f"above {low:g}" if low_open else f"{low:g} or more"
        raise argparse.ArgumentTypeError(f"must be a finite number {bound}, got {text}")
    return value


def positive_number(text: str) -> float:
    return number(text, 0.0, low_open=True)


def nonnegative_number(text: str) -> float:
    return number(text, 0.0, low_open=False)


def fps(text: str) -> float:
    """A frame rate in (0, 100]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0 < value <= 100:
        raise argparse.ArgumentTypeError(f"must be in (0, 100], got {text}")
    return value


class Parser(argparse.ArgumentParser):
    """Bad arguments are one line on stderr and exit code 2, without the
    usage block (``--help`` shows it)."""

    def error(self, message: str) -> Any:
        self.exit(2, f"{self.prog}: error: {message}\n")


def parser() -> argparse.ArgumentParser:
    from . import __version__

    p = Parser(
        prog="robocover",
        description="Multi-robot area coverage: plan three robots over a warehouse, an office "
        "or your own ROS map.",
    )
    p.add_argument("--version", action="version", version=f"robocover {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    def add_episode_options(sp: argparse.ArgumentParser) -> None:
        sp.add_argument(
            "--scenario", default="warehouse", help="built-in scenario (see `robocover scenarios`)"
        )
        sp.add_argument(
            "--map",
            default=None,
            help="a ROS map YAML, PNG/PGM image, .npy grid or MovingAI .map instead of a scenario",
        )
        sp.add_argument(
            "--robots", type=positive_int, default=None, help="team size (scenario default: 3)"
        )
        sp.add_argument(
            "--policy",
            choices=POLICIES,
            default="mcts",
            help="policy that drives the robots (default mcts)",
        )
        sp.add_argument(
            "--seed",
            type=nonnegative_int,
            default=0,
            help="episode seed: start poses, procedural maps, planner",
        )
        sp.add_argument(
            "--steps",
            type=positive_int,
            default=None,
            help="step budget (default: derived from the task)",
        )
        sp.add_argument(
            "--sensor",
            choices=("lidar", "footprint"),
            default="lidar",
            help="what a robot sees: its LiDAR, or the floor under its footprint",
        )
        sp.add_argument(
            "--k",
            type=positive_int,
            default=None,
            help="detections a cell needs to count as covered (default: 2 LiDAR, 1 footprint)",
        )
        sp.add_argument(
            "--iterations",
            type=positive_int,
            default=1200,
            help="MCTS simulations per decision (default 1200)",
        )
        sp.add_argument(
            "--time-limit",
            type=positive_number,
            default=0.75,
            help="MCTS seconds per decision at most (default 0.75)",
        )
        sp.add_argument(
            "--action-set",
            choices=("top3", "raw"),
            default="top3",
            help="a robot's actions: its three best feasible moves, or all 15 candidates",
        )

    def add_rate_option(sp: argparse.ArgumentParser) -> None:
        sp.add_argument(
            "--rate",
            type=positive_number,
            default=RATE_HZ,
            help=f"ROS samples per second of simulated time (default {RATE_HZ:g} Hz)",
        )

    def add_bag_options(sp: argparse.ArgumentParser) -> None:
        add_rate_option(sp)
        sp.add_argument(
            "--start-time",
            type=nonnegative_number,
            default=0.0,
            help="ROS stamp of the episode's start, seconds (default 0: a bag of the same "
            "run is the same file)",
        )

    def add_live_options(sp: argparse.ArgumentParser) -> None:
        add_episode_options(sp)
        add_rate_option(sp)
        sp.add_argument(
            "--speed",
            type=nonnegative_number,
            default=1.0,
            help="simulated seconds per wall-clock second (default 1: real time; 0: unpaced)",
        )
        sp.add_argument(
            "--episodes",
            type=nonnegative_int,
            default=0,
            help="episodes to play, seeds seed, seed+1, ... (default 0: until Ctrl-C)",
        )

    def add_run_options(sp: argparse.ArgumentParser, out: str) -> None:
        add_episode_options(sp)
        sp.add_argument(
            "--video", choices=VIDEO_KINDS, default="gif", help="video of the run (default gif)"
        )
        sp.add_argument(
            "--no-compare",
            dest="compare",
            action="store_false",
            help="no greedy curve in the summary",
        )
        sp.add_argument("--out", default=out, help=f"output folder (default {out})")
        sp.add_argument("--quiet", action="store_true", help="no progress bar")
        sp.add_argument(
            "--bag",
            default=None,
            metavar="PATH.mcap",
            help="also write the run as a ROS 2 bag (MCAP; needs the ros extra)",
        )
        add_bag_options(sp)

    demo = sub.add_parser(
        "demo", help="MCTS drives three robots over the warehouse; writes robocover-demo/"
    )
    add_run_options(demo, "robocover-demo")
    run = sub.add_parser("run", help="any scenario or map, any built-in policy")
    add_run_options(run, "robocover-run")
    record = sub.add_parser(
        "record", help="write a recorded run folder as a ROS 2 bag (MCAP), replaying its actions"
    )
    record.add_argument("run_dir", help="a folder written by `robocover run` or `robocover demo`")
    record.add_argument("bag", help="the bag to write, e.g. run.mcap")
    add_bag_options(record)
    serve = sub.add_parser("serve", help="stream live runs to Foxglove over its WebSocket protocol")
    add_live_options(serve)
    serve.add_argument(
        "--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)"
    )
    serve.add_argument(
        "--port", type=int, default=8765, help="port (default 8765; 0: any free one)"
    )
    ros = sub.add_parser("ros", help="publish live runs on ROS 2 through rclpy (needs ROS 2)")
    add_live_options(ros)
    render = sub.add_parser(
        "render",
        help="re-render the video of a run directory, or draw one from a ROS 2 bag (.mcap)",
    )
    render.add_argument(
        "run_dir",
        help="a folder written by `robocover run` or `robocover demo`, or a bag (.mcap): "
        "its video is drawn from the bag's messages",
    )
    render.add_argument(
        "--out",
        default=None,
        help="video path (default: coverage.gif or animation.gif in the run folder, or beside "
        "the bag)",
    )
    render.add_argument(
        "--video",
        choices=("gif", "mp4"),
        default=None,
        help="video kind (default: --out's, else gif)",
    )
    render.add_argument(
        "--fps", type=fps, default=FPS, help=f"frames per second, (0, 100] (default {FPS})"
    )
    render.add_argument(
        "--trust",
        action="store_true",
        help="load the map file run.json names (by default the grid recorded in episode.npz "
        "stands in for it, so that a folder from elsewhere opens no other file)",
    )
    render.add_argument(
        "--style",
        choices=("engine", "matplotlib"),
        default="engine",
        help="engine: replay the actions and redraw the frames (coverage.gif); "
        "matplotlib: the annotated debugging animation from the recording (animation.gif)",
    )
    sub.add_parser("scenarios", help="list the built-in scenarios")
    bench = sub.add_parser(
        "bench",
        help="run a benchmark suite (smoke, standard, full, scaling or a TOML file); "
        "`bench report DIR` rebuilds a run's report",
        description="Runs every cell (scenario, team size, sensor, policy, seed) of a suite and "
        "writes results.parquet, results.csv, run.json, leaderboard.md and plots/ into --out. "
        "`robocover bench report DIR` rebuilds the report from a run's saved rows.",
    )
    bench.add_argument(
        "suite",
        help="a built-in suite (smoke, standard, full, scaling), a suite TOML file, or report",
    )
    bench.add_argument("dir", nargs="?", default=None, help="with report: the run's folder")
    bench.add_argument("--out", default=None, help="output folder (default robocover-bench/SUITE)")
    bench.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local: worker processes on this machine; ray: Ray tasks (default local)",
    )
    bench.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="worker processes, or the CPUs of a local Ray instance (default: one per CPU)",
    )
    bench.add_argument(
        "--resume", action="store_true", help="skip the cells already saved in --out"
    )
    bench.add_argument(
        "--address",
        default=None,
        help="the Ray cluster to join (default: RAY_ADDRESS, else a new local instance)",
    )
    bench.add_argument(
        "--checkpoint",
        default=None,
        help="a baselines/ppo_masked.py checkpoint for the suite's ppo policy "
        "(without one it is left out)",
    )
    bench.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    p = parser()
    words = list(sys.argv[1:] if argv is None else argv)
    # A flag before any command would otherwise be reported as a missing
    # command; name it instead.
    if words and words[0].startswith("-") and words[0] not in ("-h", "--help", "--version"):
        p.error(f"unrecognized argument {words[0]!r} before the command")
    args = p.parse_args(words)
    terminated = False

    def on_sigterm(signum: int, frame: Any) -> None:
        # timeout, kill and job schedulers stop a command with SIGTERM:
        # unwound like Ctrl-C, so that partial files are removed and a
        # bench's workers stopped, not left playing their cells. Once: a
        # second SIGTERM must not cut that clean-up short.
        nonlocal terminated
        if not terminated:
            terminated = True
            raise KeyboardInterrupt

    # Handlers can be set from the main thread only (main() may run in another).
    watch = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, on_sigterm) if watch else None
    commands = {
        "scenarios": cmd_scenarios,
        "render": cmd_render,
        "record": cmd_record,
        "serve": cmd_serve,
        "ros": cmd_ros,
        "bench": cmd_bench,
    }
    try:
        code = commands.get(args.command, cmd_run)(args)
    except (RobocoverError, OSError, RuntimeError) as err:
        p.exit(2, f"robocover: error: {err}\n")
    except KeyboardInterrupt:
        code = 130
    finally:
        if watch:
            signal.signal(signal.SIGTERM, previous or signal.SIG_DFL)
    # serve and ros end on Ctrl-C by design, and say so with 0.
    return 128 + signal.SIGTERM if terminated else code


if __name__ == "__main__":
    sys.exit(main())
