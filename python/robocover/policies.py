"""Built-in policies. Each has ``act(env) -> {agent: action}`` for a
:class:`robocover.parallel.CoverageEnv` (or anything whose ``unwrapped`` is
one)."""

from __future__ import annotations

import os
from collections import deque
from typing import Any

import numpy as np

from . import _core, convert
from .errors import ActionError, ConfigError
from .parallel import CoverageEnv
from .plan import Plan, make_plan

POLICIES = ("mcts", "greedy", "random", "sweep")


def make_policy(name: str, seed: int | None = None, **options: Any) -> Any:
    """The built-in policy called ``name`` (one of ``POLICIES``). ``options``
    are ``MCTSPolicy``'s keywords; greedy and random have none and take no
    notice of them, so that one set of options serves every name."""
    if name == "mcts":
        return MCTSPolicy(seed=seed, **options)
    if name == "greedy":
        return GreedyPolicy()
    if name == "random":
        return RandomPolicy(seed)
    if name == "sweep":
        return SweepPolicy()
    raise ConfigError(f"policy must be one of {', '.join(POLICIES)}, got {name!r}")


def _base(env: Any) -> Any:
    """The robocover parallel env under ``env`` (itself, the AEC env or a
    PettingZoo wrapper of either), reset at least once."""
    base = getattr(env, "unwrapped", None)
    if not isinstance(base, CoverageEnv):
        raise TypeError(
            "act() takes a robocover PettingZoo env (robocover.parallel_env(), "
            f"robocover.env() or a wrapper of one), got {type(base or env).__name__}"
        )
    if base._core.episodes == 0:
        raise ActionError("call env.reset() before act()")
    return base


def _per_agent(base: Any, actions: list[int]) -> dict[str, int]:
    """A joint action (robot 0 first) as the dict ``step`` takes."""
    return {a: actions[base.possible_agents.index(a)] for a in base.agents}


class GreedyPolicy:
    """Every robot's best-scored feasible candidate: action 0 in ``top3``,
    that candidate's own index with ``action_set="raw"``."""

    def act(self, env: Any) -> dict[str, int]:
        base = _base(env)
        return _per_agent(base, base._core.best_actions())


#: Metres a robot must cover to count as having got somewhere, and the
#: steps without that after which SweepPolicy lets the guidance drive it.
_MOVED = 0.5
_STUCK_STEPS = 15


class SweepPolicy:
    """A classic multi-robot coverage path planner, as a baseline inside
    robocover: the reachable cells are split into one connected region per
    robot, of near-equal size (grown breadth-first from the robots' cells,
    the smallest region taking the next cell each time); each region is
    ordered into back-and-forth lanes one cell wide by a depth-first walk
    that follows the region's connectivity (along a row while it can, then to
    the next row, turning back; what a lane skipped is taken on the way
    back); and each robot drives its route through the env's own motion
    model and candidates, the engine steering it toward the next route cell
    still worth visiting (for the footprint sensor: not yet covered; for the
    LiDAR: with an uncovered cell in or beside it), by the same scores and
    standoff rule as the guidance. A robot whose route is done takes its best
    ranked action, which leads it to what is left. With ``action_set="top3"``
    it chooses among the three ranked actions only; ``"raw"`` lets it take
    any candidate. The plan is made at the first decision of each episode."""

    def __init__(self) -> None:
        self._routes: list[list[int]] = []
        self._next: list[int] = []
        self._anchor: list[np.ndarray] = []
        self._idle: list[int] = []
        self._episode: tuple[Any, int] | None = None

    def act(self, env: Any) -> dict[str, int]:
        base = _base(env)
        core = base._core
        # A new env or a reset starts a new plan; the core itself is kept
        # (not its id, which a new object could reuse).
        episode = (core, core.episodes)
        if self._episode is None or self._episode[0] is not core or self._episode[1] != episode[1]:
            self._plan(core)
        self._episode = episode
        grid = core.uncovered()
        if core.sensor_kind == "lidar":
            # A lane cell is worth driving to while it or a neighbour is
            # uncovered: the LiDAR sees far more than the cell itself.
            near = grid.copy()
            near[1:] |= grid[:-1]
            near[:-1] |= grid[1:]
            near[:, 1:] |= grid[:, :-1]
            near[:, :-1] |= grid[:, 1:]
            pending = near.ravel()
        else:
            pending = grid.ravel()
        poses = core.poses()
        targets: list[int | None] = []
        for i, route in enumerate(self._routes):
            k = self._next[i]
            while k < len(route) and not pending[route[k]]:
                k += 1
            self._next[i] = k
            # A robot that has not got anywhere for a while (steering and
            # the few actions it may take pulling it two ways) follows the
            # guidance until it has.
            if np.hypot(*(poses[i, :2] - self._anchor[i])) > _MOVED:
                self._anchor[i] = poses[i, :2].copy()
                self._idle[i] = 0
            else:
                self._idle[i] += 1
            stuck = self._idle[i] >= _STUCK_STEPS
            targets.append(route[k] if k < len(route) and not stuck else None)
        return _per_agent(base, core.steer(targets))

    def _plan(self, core: Any) -> None:
        reach = core.reachable()
        rows, cols = reach.shape
        starts = [divmod(cell, cols) for cell in core.robot_cells()]
        label = _balanced_regions(reach, starts)
        self._routes = []
        for i in range(len(starts)):
            cells = np.argwhere(label == i)
            if len(cells) == 0:
                self._routes.append([])
                continue
            start = starts[i] if label[starts[i]] == i else (int(cells[0][0]), int(cells[0][1]))
            self._routes.append([r * cols + c for r, c in _lane_route(label == i, start)])
        self._next = [0] * len(starts)
        self._anchor = [p[:2].copy() for p in core.poses()]
        self._idle = [0] * len(starts)


def _balanced_regions(reach: np.ndarray, starts: list[tuple[int, int]]) -> np.ndarray:
    """One connected region of ``reach`` per start cell (-1 outside every
    region): each grows by one 4-neighbour at a time, the smallest region
    first, up to an equal share of the cells; cells that no region could
    take within its share (walled in by full regions) then go to the
    smallest region next to them. Every region stays connected."""
    rows, cols = reach.shape
    label = np.full(reach.shape, -1, dtype=np.int64)
    sizes = [0] * len(starts)
    for i, start in enumerate(starts):
        # Robots that share a cell: the later one seeds at the nearest
        # reachable cell still free.
        cell = _nearest_free(reach, label, start)
        if cell is not None:
            label[cell] = i
            sizes[i] = 1
    share = -(-int(reach.sum()) // len(starts))
    for cap in (share, None):
        fronts = [deque(np.argwhere(label == i).tolist()) for i in range(len(starts))]
        while True:
            growing = [i for i, f in enumerate(fronts) if f and (cap is None or sizes[i] < cap)]
            if not growing:
                break
            i = min(growing, key=lambda j: (sizes[j], j))
            r, c = fronts[i][0]
            for nr, nc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if 0 <= nr < rows and 0 <= nc < cols and reach[nr, nc] and label[nr, nc] == -1:
                    label[nr, nc] = i
                    sizes[i] += 1
                    fronts[i].append((nr, nc))
                    break
            else:
                fronts[i].popleft()
    return label


def _lane_route(region: np.ndarray, start: tuple[int, int]) -> list[tuple[int, int]]:
    """Every cell of ``region`` in back-and-forth lanes: a depth-first walk
    from ``start`` that carries on along its row while it can, steps to the
    next row (up, then down) and turns back when the row ends. Depth-first,
    so the route follows the region's connectivity (a spanning tree of its
    cells, as in spanning-tree coverage) instead of jumping across walls;
    what a lane skipped is picked up on the way back."""
    rows, cols = region.shape
    seen = np.zeros(region.shape, dtype=bool)
    route: list[tuple[int, int]] = []
    stack = [(start, 1)]
    while stack:
        (r, c), lane = stack.pop()
        if seen[r, c]:
            continue
        seen[r, c] = True
        route.append((int(r), int(c)))
        # Least preferred first: the stack pops the last one pushed.
        for dr, dc, turn in ((0, -lane, -lane), (-1, 0, -lane), (1, 0, -lane), (0, lane, lane)):
            nr, nc = r + dr, c + dc
            if 0 <= nr < rows and 0 <= nc < cols and region[nr, nc] and not seen[nr, nc]:
                stack.append(((nr, nc), turn))
    return route


def _nearest_free(
    reach: np.ndarray, label: np.ndarray, start: tuple[int, int]
) -> tuple[int, int] | None:
    """The reachable, unlabelled cell nearest ``start`` in 4-connected steps
    (``start`` itself when it is one), or None."""
    rows, cols = reach.shape
    seen = {start}
    queue = deque([start])
    while queue:
        r, c = queue.popleft()
        if reach[r, c] and label[r, c] == -1:
            return (r, c)
        for nr, nc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= nr < rows and 0 <= nc < cols and (nr, nc) not in seen:
                seen.add((nr, nc))
                queue.append((nr, nc))
    return None


class RandomPolicy:
    """Uniform over each robot's legal actions, from a seeded generator."""

    def __init__(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(convert.policy_seed(seed))

    def act(self, env: Any) -> dict[str, int]:
        base = _base(env)
        masks = base.action_masks()
        out = {}
        for agent in base.agents:
            legal = np.flatnonzero(masks[base.possible_agents.index(agent)])
            out[agent] = int(self._rng.choice(legal))
        return out


class MCTSPolicy:
    """Monte Carlo Tree Search over joint actions, run in the engine.

    Each decision runs ``iterations`` simulations (stopping early after
    ``time_limit`` seconds; None for no limit) over two root-parallel trees
    on ``threads`` threads (default: every core), and plays the most visited
    action, unless the guidance's own move (what the greedy policy plays)
    is valued within 10 % of it. Before departing from the guidance it
    plays the guidance out to the episode's end from both moves and keeps
    the search's only if that reaches the target no later (a fortified
    rollout), so the planner never needs more steps than the greedy policy
    from the same start; ``finish_check=False`` turns the check off. A
    search that has gained no coverage for 10 steps hands the decision to
    the guidance until coverage grows. Teams
    up to 4 robots search joint actions (3^N per node), larger ones
    per-robot (decoupled) statistics; ``mode`` forces either. With
    ``reuse=True`` trees are kept between decisions when the world is where
    the last plan led. The trees keep at most ``memory_mb`` megabytes of
    worlds (None: 1 plus 1 per robot, at most 8, and 1 less for two or
    more robots on the raw action set, whose statistics take about that
    much more); past it the least
    visited nodes' worlds are dropped and replayed when the search comes
    back, which changes no decision, only the time it takes.
    With ``time_limit=None`` and a ``seed`` the decisions do not depend on
    the thread count or the machine's speed; with a time limit that cuts a
    search short they can. ``last_stats`` holds the last decision's phase,
    iterations, wall time, nodes (and how many were reused), depth, root
    visits, chosen actions, expected CPR gain, tree bytes, the expected
    line, ``finish`` (the step at which the checked line reaches the
    target; None when it would not within ``max_cycles``) and ``choice``
    (``"search"``, ``"guidance"`` or ``"rollout"``: whose move was played).
    """

    def __init__(
        self,
        iterations: int = 1200,
        time_limit: float | None = 0.75,
        c: float = 1.414,
        threads: int | None = None,
        seed: int | None = None,
        depth: int = 2,
        mode: str = "auto",
        overlap_weight: float = 10.0,
        reuse: bool = False,
        replan_components: int | None = 5,
        cleanup_cpr: float | None = 0.95,
        finish_check: bool = True,
        memory_mb: float | None = None,
    ) -> None:
        self.threads = (os.cpu_count() or 1) if threads is None else threads
        self._args = dict(
            iterations=iterations,
            time_limit=time_limit,
            c=c,
            threads=threads,
            depth=depth,
            mode=mode,
            overlap_weight=overlap_weight,
            reuse=reuse,
            replan_components=replan_components,
            cleanup_cpr=cleanup_cpr,
            finish_check=finish_check,
            memory_mb=memory_mb,
        )
        self._planner = _core.CorePlanner(
            iterations=iterations,
            time_limit=convert.optional_number("time_limit", time_limit),
            c=convert.number("c", c),
            threads=self.threads,
            depth=depth,
            mode=mode,
            overlap_weight=convert.number("overlap_weight", overlap_weight),
            reuse=convert.flag("reuse", reuse),
            replan_components=replan_components,
            cleanup_cpr=convert.optional_number("cleanup_cpr", cleanup_cpr),
            finish_check=convert.flag("finish_check", finish_check),
            memory_mb=convert.optional_number("memory_mb", memory_mb),
        )
        self._rng = np.random.default_rng(convert.policy_seed(seed))
        self.last_stats: dict[str, Any] | None = None

    def __getstate__(self) -> dict[str, Any]:
        # The search trees are dropped: a copy searches afresh, with the
        # same settings and the same random stream.
        return {"args": self._args, "rng": self._rng, "last_stats": self.last_stats}

    def __setstate__(self, saved: dict[str, Any]) -> None:
        self.__init__(**saved["args"])  # type: ignore[misc]
        self._rng, self.last_stats = saved["rng"], saved["last_stats"]

    def act(self, env: Any) -> dict[str, int]:
        base = _base(env)
        return _per_agent(base, self._decide(base))

    def plan(self, env: Any, start_time: float | None = None) -> Plan:
        """Decides like :meth:`act` and returns the timestamped, smoothed plan
        of the line the search expects to follow; ``plan.actions[0]`` is the
        decision. ``start_time`` defaults to the env's clock (steps x dt)."""
        base = _base(env)
        self._decide(base)
        stats = self.last_stats or {}
        line = stats.get("line") or [stats["actions"]]
        return make_plan(base, line, start_time, stats)

    def _decide(self, base: Any) -> list[int]:
        core = base._core
        if core.steps == 0:
            self._planner.clear()
        actions, self.last_stats = self._planner.plan(core, int(self._rng.integers(2**63)))
        return actions


def plan_line(policy: Any) -> list[list[int]] | None:
    """The line of joint actions an MCTS policy's last decision expected
    (what its plan follows; its decision alone in the clean-up phase), or
    None for the other policies."""
    stats = getattr(policy, "last_stats", None)
    if not isinstance(policy, MCTSPolicy) or not stats:
        return None
    return stats.get("line") or [stats["actions"]]
