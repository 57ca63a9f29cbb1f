"""Inference for checkpoints of ``baselines/ppo_masked.py``: its network and
the masked argmax (or sampled) action. The training script imports these,
so the network that trains and the one that plays are one definition.
Needs torch (the ``rl`` extra)."""

from __future__ import annotations

import os

import numpy as np
import torch
from torch import nn

#: Features per action (see the env card's Action features).
FEATURES = 5
#: The logit an illegal action gets: far below any legal one, yet finite, so
#: that the softmax and the entropy stay free of NaN.
MASKED_LOGIT = -1e8
#: The hidden layers' activations a network can have. Checkpoints made
#: before the choice existed are tanh networks.
ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh}


#: The observation's layout (the env card): a heatmap first and the
#: uncovered components last, which every robot of a world shares, around
#: the robots' poses, which each robot sees in its own order.
HEATMAP, COMPONENTS = 256, 15


class Agent(nn.Module):
    """A shared body reads the robot's observation; each action's logit adds
    what its features and rank say to it (a first layer over [body, features,
    rank] split in two, so the body's part is computed once, not once per
    action); the value reads the body alone.

    Observations come as rows (B, L), or grouped by world as (W, N, L) with
    features (W, N, A, 5) and masks (W, N, A). Grouped, the body's first
    layer reads the part every robot of a world shares (heatmap and
    components, nine tenths of a row) once per world instead of once per
    robot: the same products, summed in another order.

    ``activation`` is one of :data:`ACTIVATIONS`."""

    def __init__(self, obs_len: int, n_actions: int, hidden: int, activation: str = "relu") -> None:
        super().__init__()
        if activation not in ACTIVATIONS:
            raise ValueError(
                f"activation must be one of {', '.join(ACTIVATIONS)}, got {activation!r}"
            )
        layer = ACTIVATIONS[activation]
        self.n_actions = n_actions
        self.body = nn.Sequential(
            nn.Linear(obs_len, hidden), layer(), nn.Linear(hidden, hidden), layer()
        )
        # Stateless, so the checkpoint's keys are those of before the choice.
        self.act = layer()
        self.from_body = nn.Linear(hidden, hidden)
        self.from_action = nn.Linear(FEATURES + n_actions, hidden, bias=False)
        self.logit = nn.Linear(hidden, 1)
        self.value = nn.Linear(hidden, 1)
        self.register_buffer("rank", torch.eye(n_actions))
        # CleanRL's small last layers: a near-uniform first policy, values near 0.
        nn.init.orthogonal_(self.logit.weight, 0.01)
        nn.init.orthogonal_(self.value.weight, 1.0)

    def _first_layer(self, obs: torch.Tensor) -> torch.Tensor:
        first = self.body[0]
        if obs.dim() != 3:
            return first(obs)
        w, own = first.weight, slice(HEATMAP, obs.shape[-1] - COMPONENTS)
        world = obs[:, 0]
        shared = world[:, :HEATMAP] @ w[:, :HEATMAP].T + world[:, own.stop :] @ w[:, own.stop :].T
        return shared.unsqueeze(1) + obs[:, :, own] @ w[:, own].T + first.bias

    def forward(
        self, obs: torch.Tensor, features: torch.Tensor, mask: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Masked logits (..., A) and values (...) for observations (..., L),
        features (..., A, 5) and legal actions (..., A) bool."""
        h = self.body[1:](self._first_layer(obs))
        rank = self.rank.expand(*features.shape[:-1], self.n_actions)
        joint = self.from_body(h).unsqueeze(-2) + self.from_action(torch.cat([features, rank], -1))
        logits = self.logit(self.act(joint)).squeeze(-1)
        return logits.masked_fill(~mask, MASKED_LOGIT), self.value(h).squeeze(-1)


def read_checkpoint(path: str | os.PathLike) -> dict:
    """What a checkpoint file holds: the weights, the training arguments and
    the observation and action sizes. Read as a full pickle, so that older
    checkpoints, whose action count was a numpy scalar, load too (newer ones
    hold plain numbers and tensors only): load only checkpoints you trust."""
    return torch.load(path, map_location="cpu", weights_only=False)


def agent_from(saved: dict) -> Agent:
    """The network of a checkpoint's contents, ready to play."""
    args = saved["args"]
    agent = Agent(
        saved["obs_len"], saved["n_actions"], args["hidden"], args.get("activation", "tanh")
    )
    agent.load_state_dict(saved["model"])
    agent.eval()
    return agent


def load_agent(path: str | os.PathLike) -> tuple[Agent, dict]:
    """The network a checkpoint holds and the arguments it was trained with."""
    saved = read_checkpoint(path)
    return agent_from(saved), saved


class PPOPolicy:
    """A trained Agent as a policy of parallel envs made with
    ``action_features=True``: ``act(observations, infos)`` takes what the
    env's reset or step returned and gives each live robot's most probable
    legal action, or a sample with ``stochastic=True``."""

    def __init__(self, agent: Agent, stochastic: bool = False, seed: int = 0) -> None:
        self.agent, self.stochastic = agent, stochastic
        self._gen = torch.Generator().manual_seed(seed)

    def act(self, observations: dict, infos: dict) -> dict[str, int]:
        agents = list(observations)
        if agents and "action_features" not in infos[agents[0]]:
            raise ValueError("PPOPolicy needs an env made with action_features=True")
        obs = torch.from_numpy(np.stack([observations[a] for a in agents]))
        features = torch.from_numpy(np.stack([infos[a]["action_features"] for a in agents]))
        mask = torch.from_numpy(np.stack([infos[a]["action_mask"] for a in agents]).astype(bool))
        with torch.no_grad():
            logits, _ = self.agent(obs, features, mask)
        if self.stochastic:
            probs = torch.softmax(logits, -1)
            actions = torch.multinomial(probs, 1, generator=self._gen).squeeze(-1)
        else:
            actions = logits.argmax(-1)
        return dict(zip(agents, actions.tolist()))
