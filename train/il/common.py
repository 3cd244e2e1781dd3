"""Configurations, the B.2 network, replay of expert logs and evaluation."""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

import usar
from shared import entropy_seed  # noqa: F401 (the runs import it from here)

ROWS, COLS, CH = 17, 28, 6
N_ACTIONS = 10
CHANNEL_MAX = np.array([11, 8, 3, 4, 8, 0x3F], np.float32)

# The thesis's four top-left configurations (figure 5.3; docs/fidelity.md,
# docs/agents.md): 100 s episodes (400 steps), no planning stage, a second
# player within 2 cells of a critical victim, and none of the Study 3
# features (the plain thesis environment, ``Features::none()``). Markers
# must be off anyway so that a log replays exactly through GridEnv, which
# takes no marker commands.
BASE = {
    "region": "top-left",
    "planning": False,
    "mission_steps": 400,
    "critical_radius": 2,
    "features": {"secondary_collapse": False, "task_visibility": False, "markers": False, "signals": False,
                 "perturbations": False},
}
CONFIGS = {
    "fixed-hard": {**BASE, "randomization": "fixed", "collaboration": "hard"},
    "fixed-soft": {**BASE, "randomization": "fixed", "collaboration": "soft"},
    "victims": {**BASE, "randomization": "victims", "collaboration": "mission"},
    "all": {**BASE, "randomization": "all", "collaboration": "mission"},
}
METRICS = ("reward", "m1", "rubble_cleared", "regular_stabilized", "critical_stabilized", "evacuated")


class GridNet(nn.Module):
    """Appendix B.2: 3x3 conv -> 16, 3x3 conv -> 32 (padding 1), a conv the size
    of the 17 x 28 grid -> 1 x 1 x 32, then 1 x 1 convs to the action logits
    (the policy) and, for online RL, to the value; ReLU between. The input is
    the raw (17, 28, 6) observation, divided by each channel's maximum
    inside the network. One network for all agents, no identity input."""

    def __init__(self) -> None:
        super().__init__()
        self.register_buffer("scale", torch.from_numpy(1.0 / CHANNEL_MAX))
        self.conv1 = nn.Conv2d(CH, 16, 3, padding=1)
        self.conv2 = nn.Conv2d(16, 32, 3, padding=1)
        # The conv the size of the grid. Applied as the equal matrix product
        # (its output is 1 x 1): PyTorch's CPU backward of a kernel this large
        # is about 20 times slower than the product's.
        self.conv3 = nn.Conv2d(32, 32, (ROWS, COLS))
        self.pi = nn.Conv2d(32, N_ACTIONS, 1)
        self.v = nn.Conv2d(32, 1, 1)

    def features(self, obs: torch.Tensor) -> torch.Tensor:
        x = (obs.float() * self.scale).permute(0, 3, 1, 2)  # (B, 6, 17, 28)
        x = torch.relu(self.conv2(torch.relu(self.conv1(x))))
        x = torch.relu(F.linear(x.flatten(1), self.conv3.weight.flatten(1), self.conv3.bias))
        return x[:, :, None, None]  # (B, 32, 1, 1)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """obs (B, 17, 28, 6) -> logits (B, 10), value (B,)."""
        h = self.features(obs)
        return self.pi(h).flatten(1), self.v(h).flatten(1)[:, 0]


class PolicyOnly(nn.Module):
    """The exported graph: observation -> action logits (masking is the caller's)."""

    def __init__(self, net: GridNet) -> None:
        super().__init__()
        self.net = net

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        h = self.net.features(obs)
        return self.net.pi(h).flatten(1)


def replay(config: dict, seed: int, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Re-plays an expert episode through GridEnv: each agent's observation
    before each step, uint8 (T, 3, 17, 28, 6), its action mask (T, 3, 10) and
    the final score."""
    env = usar.GridEnv(config=config)
    obs, _ = env.reset(seed=int(seed))
    names = env.possible_agents
    t = len(actions)
    out = np.empty((t, 3, ROWS, COLS, CH), np.uint8)
    masks = np.empty((t, 3, N_ACTIONS), np.int8)
    for k in range(t):
        for i, a in enumerate(names):
            out[k, i] = obs[a]["observation"]
            masks[k, i] = obs[a]["action_mask"]
        obs, *_ = env.step(dict(zip(names, actions[k].tolist())))
        if not env.agents:
            out, masks = out[: k + 1], masks[: k + 1]
            break
    return out, masks, env.score


def episode_metrics(events: list[dict], rewards: float, score: int) -> dict:
    m = {"reward": float(rewards), "m1": float(score), "rubble_cleared": 0.0, "regular_stabilized": 0.0,
         "critical_stabilized": 0.0, "evacuated": 0.0}
    for e in events:
        kind = e.get("event")
        if kind == "rubble_cleared":
            m["rubble_cleared"] += 1
        elif kind == "victim_stabilized":
            m["critical_stabilized" if e.get("victim_type") == "C" else "regular_stabilized"] += 1
        elif kind == "victim_evacuated" and e.get("success"):
            m["evacuated"] += 1
    return m


@torch.no_grad()
def evaluate(net: GridNet, config: dict, episodes: int, seed: int, greedy: bool = False) -> list[dict]:
    """``episodes`` episodes (seeds ``child_seed(seed, k)``), all stepped together,
    actions sampled from the masked policy (argmax with ``greedy``)."""
    envs = [usar.GridEnv(config=config) for _ in range(episodes)]
    obs = [e.reset(seed=usar.child_seed(seed, k))[0] for k, e in enumerate(envs)]
    names = envs[0].possible_agents
    gen = torch.Generator().manual_seed(seed % (1 << 63))
    events: list[list[dict]] = [[] for _ in envs]
    rew = np.zeros(episodes)
    live = list(range(episodes))
    while live:
        o = torch.from_numpy(np.stack([[obs[k][a]["observation"] for a in names] for k in live]).reshape(-1, ROWS, COLS, CH))
        m = torch.from_numpy(np.stack([[obs[k][a]["action_mask"] for a in names] for k in live]).reshape(-1, N_ACTIONS))
        logits, _ = net(o)
        logits = logits.masked_fill(m == 0, -1e9)
        act = logits.argmax(-1) if greedy else torch.multinomial(torch.softmax(logits, -1), 1, generator=gen)[:, 0]
        act = act.reshape(len(live), 3).numpy()
        nxt = []
        for j, k in enumerate(live):
            obs[k], r, _, _, _ = envs[k].step(dict(zip(names, act[j].tolist())))
            rew[k] += sum(r.values())
            events[k] += envs[k].events()
            if envs[k].agents:
                nxt.append(k)
        live = nxt
    return [episode_metrics(events[k], rew[k], envs[k].score) for k in range(episodes)]


def bootstrap_ci(x, resamples: int = 20, seed: int = 0) -> dict:
    x = np.asarray(x, float)
    means = np.random.default_rng(seed).choice(x, size=(resamples, len(x)), replace=True).mean(1)
    return {"mean": float(x.mean()), "lo": float(np.percentile(means, 2.5)), "hi": float(np.percentile(means, 97.5))}


def summarize(rows: list[dict], seed: int = 0) -> dict:
    return {k: bootstrap_ci([r[k] for r in rows], seed=seed) for k in METRICS}
