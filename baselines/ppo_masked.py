"""Masked PPO with one policy shared by every robot, on robocover.VectorEnv.

    python baselines/ppo_masked.py --total-steps 2000000 --out runs/ppo

One file in the CleanRL manner: the arguments are the dataclass below (each
field is a flag: ``--num-envs 64``, ``--no-anneal-lr``); the network, the
rollout, the advantage estimate and the update follow one after another.
Every robot of every env is one row of the batch and the same network drives
them all (parameter sharing); each row's observation is its own ego-first
one, and the reward is the team's. An action's logit comes from the robot's
observation together with that action's five features (speed, turn rate,
uncovered cells its end sees, path, heading change) and its rank, because
which candidate an action index runs changes every step. Illegal actions get
a logit of -1e8 before the softmax, so they are never sampled and carry no
gradient.

Writes into ``--out``: ``progress.csv`` (one row per update: env-steps,
throughput with the env / inference / learner split, episodes, steps to full
coverage, losses), ``checkpoint.pt`` (the network and the arguments, for
``baselines/evaluate.py``), ``learning_curve.png``, and TensorBoard events
when the ``tensorboard`` package is installed. An env-step is one step of one
world (all its robots at once), as in the README's performance table.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import robocover
import torch
from robocover.bench.ppo import ACTIVATIONS, FEATURES, Agent
from torch import nn


@dataclass
class Args:
    scenario: str = "warehouse"
    robots: int = 3
    seed: int = 0
    total_steps: int = 2_000_000
    """env-steps to train for (one step of one world)"""
    num_envs: int = 128
    num_steps: int = 64
    """steps per env in each rollout"""
    threads: int = 2
    """engine threads stepping the batch"""
    torch_threads: int = 1
    """torch threads while the rollout runs (the engine's threads share the cores)"""
    learner_threads: int = 2
    """torch threads for the update, when the engine is idle"""
    max_cycles: int = 0
    """episode length; 0 keeps the scenario's"""
    hidden: int = 64
    activation: str = "relu"
    """the hidden layers': relu, or tanh (the earlier networks'; dearer to compute on a CPU)"""
    lr: float = 2e-3
    anneal_lr: bool = True
    gamma: float = 0.99
    gae_lambda: float = 0.95
    reward_scale: float = 0.1
    """the team reward (about 100 per episode) times this, so values stay near 1-10"""
    update_epochs: int = 2
    minibatches: int = 4
    clip: float = 0.2
    ent_coef: float = 0.003
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    out: str = "runs/ppo_masked"
    reference_seeds: int = 30
    """seeds greedy and random legal play are measured on, for the curve's reference lines"""


def parse(argv: list[str] | None = None) -> Args:
    """The dataclass's fields as flags; a bad value is one line and exit 2."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f in fields(Args):
        flag = "--" + f.name.replace("_", "-")
        if isinstance(f.default, bool):
            p.add_argument(flag, action=argparse.BooleanOptionalAction, default=f.default)
        else:
            p.add_argument(flag, type=type(f.default), default=f.default)
    args = Args(**vars(p.parse_args(argv)))
    positive = ("robots", "total_steps", "num_envs", "num_steps", "threads", "torch_threads")
    positive += ("learner_threads", "hidden", "update_epochs", "minibatches")
    for name in positive:
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    if args.activation not in ACTIVATIONS:
        p.error(f"--activation must be one of {', '.join(ACTIVATIONS)}, got {args.activation!r}")
    if args.max_cycles < 0:
        p.error(f"--max-cycles must be 0 (the scenario's) or more, got {args.max_cycles}")
    world_steps = args.num_envs * args.num_steps
    if world_steps < args.minibatches:
        p.error(
            f"--minibatches {args.minibatches} exceeds the {world_steps} world-steps of a rollout"
        )
    return args


def reference(args: Args) -> dict[str, float | None]:
    """Mean steps to full coverage of greedy and random legal play on seeds
    past the training ones; None where an episode never finished."""
    out = {}
    for name in ("greedy", "random"):
        steps = []
        for seed in range(10_000, 10_000 + args.reference_seeds):
            env = robocover.parallel_env(
                scenario=args.scenario, n_robots=args.robots, max_cycles=args.max_cycles or None
            )
            env.reset(seed=seed)
            policy = robocover.make_policy(name, seed=seed)
            while env.agents:
                env.step(policy.act(env))
            steps.append(env.metrics()["steps_to_full"])
        out[name] = None if None in steps else float(np.mean(steps))
    return out


def plot(rows: list[dict], refs: dict[str, float | None], seeds: int, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [r["env_steps"] for r in rows]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    # The first rollout's finished episodes are only those shorter than it,
    # which flatters its mean; the curve starts at the second.
    top.plot(x[1:], [r["steps_to_full"] for r in rows[1:]], label="PPO (training episodes)")
    for (name, value), style in zip(refs.items(), ("--", ":")):
        if value is None:
            continue
        top.axhline(value, color="grey", linestyle=style, label=f"{name} ({seeds} seeds)")
    top.set_ylabel("steps to full coverage")
    top.legend()
    bottom.plot(x, [r["action0"] for r in rows], label="share of action 0 (the greedy move)")
    bottom.plot(x, [r["entropy"] for r in rows], label="policy entropy")
    bottom.set_xlabel("env-steps")
    bottom.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def train(args: Args) -> Path:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(args.torch_threads)
    # Adam's second moments of near-zero gradients fall into the subnormal
    # range, where the CPU computes many times slower; flushed to zero they
    # change nothing that matters and the optimiser step is 5x faster.
    torch.set_flush_denormal(True)
    torch.manual_seed(args.seed)
    envs = robocover.VectorEnv(
        args.num_envs,
        scenario=args.scenario,
        n_robots=args.robots,
        seed=args.seed,
        threads=args.threads,
        max_cycles=args.max_cycles or None,
        action_features=True,
    )
    e, n = envs.num_envs, envs.n_robots
    obs_len, n_actions = envs.single_observation_space.shape[0], int(envs.single_action_space.n)
    agent = Agent(obs_len, n_actions, args.hidden, args.activation)
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.lr, eps=1e-5)
    refs = reference(args)

    t, rows = args.num_steps, e * n
    obs_buf = torch.zeros((t, rows, obs_len))
    feat_buf = torch.zeros((t, rows, n_actions, FEATURES))
    mask_buf = torch.zeros((t, rows, n_actions), dtype=torch.bool)
    act_buf = torch.zeros((t, rows), dtype=torch.long)
    logp_buf = torch.zeros((t, rows))
    val_buf = torch.zeros((t, rows))
    rew_buf = torch.zeros((t, rows))
    term_buf = torch.zeros((t, rows))
    done_buf = torch.zeros((t, rows))
    # A step that resets an env (the one after its episode ended) ignores
    # the actions and is no transition: it is left out of the loss.
    valid_buf = torch.zeros((t, rows), dtype=torch.bool)

    obs, infos = envs.reset(seed=args.seed)
    next_obs = torch.from_numpy(obs.reshape(rows, -1).copy())
    next_feat = torch.from_numpy(infos["action_features"].reshape(rows, n_actions, -1).copy())
    next_mask = torch.from_numpy(infos["action_mask"].reshape(rows, -1).astype(bool))
    resetting = np.zeros(e, dtype=bool)
    updates = -(-args.total_steps // (e * t))
    step = 0
    log_rows: list[dict] = []
    writer = _tensorboard(out)
    csv_file = open(out / "progress.csv", "w", newline="")
    log = None
    start = time.perf_counter()
    env_time = infer_time = learn_time = 0.0
    try:
        for update in range(1, updates + 1):
            if args.anneal_lr:
                optimizer.param_groups[0]["lr"] = args.lr * (1 - (update - 1) / updates)
            finished: list[dict] = []
            for s in range(t):
                tic = time.perf_counter()
                obs_buf[s], feat_buf[s], mask_buf[s] = next_obs, next_feat, next_mask
                valid_buf[s] = torch.from_numpy(np.repeat(~resetting, n))
                with torch.no_grad():
                    # Grouped by world: its robots share most of a row.
                    logits, value = agent(
                        next_obs.view(e, n, -1),
                        next_feat.view(e, n, n_actions, -1),
                        next_mask.view(e, n, -1),
                    )
                    logits, value = logits.reshape(rows, -1), value.reshape(rows)
                    logp_all = torch.log_softmax(logits, -1)
                    action = torch.multinomial(logp_all.exp(), 1).squeeze(-1)
                act_buf[s], val_buf[s] = action, value
                logp_buf[s] = logp_all.gather(-1, action[:, None]).squeeze(-1)
                toc = time.perf_counter()
                obs, reward, terminated, truncated, infos = envs.step(action.numpy().reshape(e, n))
                done = terminated | truncated
                for i in np.flatnonzero(done[:, 0]):
                    finished.append(envs.metrics(int(i)))
                resetting = done[:, 0].copy()
                tac = time.perf_counter()
                rew_buf[s] = torch.from_numpy(reward.reshape(-1) * args.reward_scale)
                term_buf[s] = torch.from_numpy(terminated.reshape(-1).astype(np.float32))
                done_buf[s] = torch.from_numpy(done.reshape(-1).astype(np.float32))
                # The engine overwrites its arrays at the next step: copy.
                next_obs = torch.from_numpy(obs.reshape(rows, -1).copy())
                next_feat = torch.from_numpy(
                    infos["action_features"].reshape(rows, n_actions, -1).copy()
                )
                next_mask = torch.from_numpy(infos["action_mask"].reshape(rows, -1).astype(bool))
                step += e
                env_time += tac - toc
                infer_time += (toc - tic) + (time.perf_counter() - tac)

            tic = time.perf_counter()
            torch.set_num_threads(args.learner_threads)
            stats = _update(
                args,
                agent,
                optimizer,
                next_obs,
                next_feat,
                next_mask,
                (obs_buf, feat_buf, mask_buf, act_buf, logp_buf, val_buf),
                (rew_buf, term_buf, done_buf, valid_buf),
            )
            torch.set_num_threads(args.torch_threads)
            learn_time += time.perf_counter() - tic

            elapsed = time.perf_counter() - start
            full = [m["steps_to_full"] for m in finished if m["steps_to_full"] is not None]
            row = {
                "update": update,
                "env_steps": step,
                "seconds": round(elapsed, 2),
                "env_steps_per_s": round(step / elapsed),
                "env_s": round(env_time, 2),
                "inference_s": round(infer_time, 2),
                "learner_s": round(learn_time, 2),
                "episodes": len(finished),
                "full": len(full),
                "steps_to_full": float(np.mean(full)) if full else float("nan"),
                "final_cpr": float(np.mean([m["cpr"] for m in finished]))
                if finished
                else float("nan"),
                "action0": float((act_buf[valid_buf] == 0).float().mean()),
                **stats,
            }
            if log is None:
                log = csv.DictWriter(csv_file, fieldnames=list(row))
                log.writeheader()
            log.writerow(row)
            csv_file.flush()
            log_rows.append(row)
            if writer is not None:
                for key, value in row.items():
                    writer.add_scalar(key, value, step)
            print(
                f"update {update}/{updates} steps {step} {row['env_steps_per_s']} steps/s "
                f"steps_to_full {row['steps_to_full']:.1f} action0 {row['action0']:.2f} "
                f"entropy {row['entropy']:.3f}",
                flush=True,
            )
    finally:
        csv_file.close()
        if writer is not None:
            writer.close()
        envs.close()

    torch.save(
        {
            "model": agent.state_dict(),
            "args": asdict(args),
            "obs_len": obs_len,
            "n_actions": n_actions,
            "env_steps": step,
        },
        out / "checkpoint.pt",
    )
    plot(log_rows, refs, args.reference_seeds, out / "learning_curve.png")
    total = time.perf_counter() - start
    summary = {
        "env_steps": step,
        "seconds": round(total, 1),
        "env_steps_per_s": round(step / total),
        "env_s": round(env_time, 1),
        "inference_s": round(infer_time, 1),
        "learner_s": round(learn_time, 1),
        "reference_steps_to_full": refs,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary))
    return out


def _update(args, agent, optimizer, next_obs, next_feat, next_mask, rollout, outcome) -> dict:
    """Generalised advantage estimation, then clipped PPO epochs over
    minibatches of the rollout's valid world-steps (each with all its
    robots' rows, which share most of their observation)."""
    obs_buf, feat_buf, mask_buf, act_buf, logp_buf, val_buf = rollout
    rew_buf, term_buf, done_buf, valid_buf = outcome
    t, n = obs_buf.shape[0], args.robots
    with torch.no_grad():
        _, next_value = agent(next_obs, next_feat, next_mask)
        adv = torch.zeros_like(rew_buf)
        last = torch.zeros_like(next_value)
        for s in reversed(range(t)):
            # The observation a step returns is the next one of its own
            # episode (the final one when it ended: the engine resets at
            # the following step), so truncated episodes bootstrap from it
            # and terminated ones do not; the chain of advantages stops at
            # every episode's end.
            value_next = next_value if s == t - 1 else val_buf[s + 1]
            delta = rew_buf[s] + args.gamma * value_next * (1 - term_buf[s]) - val_buf[s]
            last = delta + args.gamma * args.gae_lambda * (1 - done_buf[s]) * last
            adv[s] = last
        returns = adv + val_buf
    # Rows run world by world, robot by robot; a world-step is valid or not
    # for all its robots. Minibatches gather their valid world-steps from
    # the buffers directly, with no copy of all the valid ones first.
    keep = valid_buf.reshape(-1, n)[:, 0].nonzero().squeeze(1)

    def worlds(buf: torch.Tensor) -> torch.Tensor:
        return buf.reshape(-1, n, *buf.shape[2:])

    b_obs, b_feat, b_mask = worlds(obs_buf), worlds(feat_buf), worlds(mask_buf)
    b_act, b_logp, b_val = worlds(act_buf), worlds(logp_buf), worlds(val_buf)
    b_adv, b_ret = worlds(adv), worlds(returns)
    size = keep.shape[0]
    mb = max(1, size // args.minibatches)
    clipfracs, kls = [], []
    for _ in range(args.update_epochs):
        order = torch.randperm(size)
        for lo in range(0, size - mb + 1, mb):
            idx = keep[order[lo : lo + mb]]
            logits, value = agent(b_obs[idx], b_feat[idx], b_mask[idx])
            logp_all = torch.log_softmax(logits, -1)
            logp = logp_all.gather(-1, b_act[idx].unsqueeze(-1)).squeeze(-1)
            ratio = (logp - b_logp[idx]).exp()
            with torch.no_grad():
                kls.append(float(((ratio - 1) - (logp - b_logp[idx])).mean()))
                clipfracs.append(float(((ratio - 1).abs() > args.clip).float().mean()))
            a = b_adv[idx]
            a = (a - a.mean()) / (a.std() + 1e-8)
            pg_loss = torch.max(-a * ratio, -a * ratio.clamp(1 - args.clip, 1 + args.clip)).mean()
            v_loss = 0.5 * ((value - b_ret[idx]) ** 2).mean()
            # Illegal actions have probability 0 exactly and add nothing.
            entropy = -(logp_all.exp() * logp_all).sum(-1).mean()
            loss = pg_loss - args.ent_coef * entropy + args.vf_coef * v_loss
            optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
            optimizer.step()
    b_ret, b_val = b_ret[keep], b_val[keep]
    var = b_ret.var()
    explained = float(1 - (b_ret - b_val).var() / var) if var > 0 else float("nan")
    return {
        "policy_loss": pg_loss.item(),
        "value_loss": v_loss.item(),
        "entropy": entropy.item(),
        "approx_kl": float(np.mean(kls)),
        "clipfrac": float(np.mean(clipfracs)),
        "explained_variance": explained,
    }


def _tensorboard(out: Path):
    """A TensorBoard writer where the tensorboard package is installed."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    return SummaryWriter(str(out / "tensorboard"))


def main(argv: list[str] | None = None) -> None:
    args = parse(argv)
    try:
        train(args)
    except robocover.RobocoverError as err:
        print(f"ppo_masked.py: error: {err}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
