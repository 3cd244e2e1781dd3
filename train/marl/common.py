"""Shared pieces of the graph-MARL runs: the env, the room graph's edges,
seeds, evaluation and bootstrap intervals (appendix B.1)."""

from __future__ import annotations

import numpy as np
import torch

import usar
from shared import entropy_seed  # noqa: F401 (the runs import it from here)

STATS = ("m1", "rubble_cleared", "regular_stabilized", "critical_stabilized", "evacuated")


def env_config(region: str, max_steps: int = 400) -> dict:
    # The thesis's settings: 400-step episodes, room contents permuted every
    # episode (the default `contents`), each agent learning from its own reward.
    return {"region": region, "max_steps": max_steps, "agent_rewards": "own"}


def edges_from_masks(region: str, seed: int = 0) -> tuple[np.ndarray, int]:
    """The room graph's undirected edges (2, 2E), read off the move masks:
    ``move to j`` is valid exactly when j neighbours the agent's node (docs/graph.md).
    Random play from uniform random start nodes until every node was seen."""
    v = usar.VecGraphEnv(n_envs=256, seed=seed, **env_config(region))
    g = v.n_nodes
    adj = np.zeros((g, g), bool)
    seen = np.zeros(g, bool)
    rng = np.random.default_rng(seed)
    for _ in range(200):
        here = v.obs["graph"][..., 13].argmax(-1)  # (E, N)
        for e in range(v.n_envs):
            for a in range(v.n_agents):
                p = here[e, a]
                adj[p] |= v.masks[e, a, :g].astype(bool)
                seen[p] = True
        if seen.all():
            break
        v.step(usar.masked_random_actions(v.masks, rng))
    assert seen.all(), f"{region}: nodes never visited {np.flatnonzero(~seen)}"
    assert (adj == adj.T).all(), "move masks are not symmetric"
    src, dst = np.nonzero(adj)
    return np.stack([src, dst]).astype(np.int64), g


def observe(v: usar.VecGraphEnv):
    o = v.obs
    return (
        torch.from_numpy(o["graph"].copy()),
        torch.from_numpy(o["agent"].copy()),
        torch.from_numpy(v.masks.copy()),
        torch.from_numpy(o["agent_id"].copy()),
    )


def stats_row(s: dict) -> dict:
    st, ev = s["stabilized"], s["evacuated"]
    return {
        "m1": float(s["m1"]),
        "rubble_cleared": float(s["rubble_cleared"]),
        "regular_stabilized": float(st[0] + st[1]),
        "critical_stabilized": float(st[2]),
        "evacuated": float(sum(ev)),
        "total_reward": float(s["total_reward"]),
    }


@torch.no_grad()
def evaluate(net, region: str, episodes: int, seed: int) -> list[dict]:
    """One episode in each of ``episodes`` environments (parent seed ``seed``),
    actions sampled from the policy; the episodes' stats."""
    v = usar.VecGraphEnv(n_envs=episodes, seed=seed, **env_config(region))
    state = net.initial_state(episodes)
    out: list[dict | None] = [None] * episodes
    gen = torch.Generator().manual_seed(seed % (1 << 63))
    while any(o is None for o in out):
        og, oa, mask, aid = observe(v)
        dist, _, state = net(og, oa, mask, aid, state)
        act = torch.multinomial(dist.probs.reshape(-1, v.n_actions), 1, generator=gen).reshape(episodes, v.n_agents)
        # A finished environment's masks are zero after auto-reset only for its
        # new episode's first step; its later episodes are ignored.
        _, _, dones, _ = v.step(act.numpy().astype(np.uint32))
        for i in np.flatnonzero(dones):
            if out[i] is None:
                out[i] = stats_row(v.finished(i))
    return out  # type: ignore[return-value]


def bootstrap_ci(x, resamples: int = 20, seed: int = 0) -> tuple[float, float, float]:
    """Mean and a 95% interval bootstrapped from ``resamples`` resamples (appendix B.1)."""
    x = np.asarray(x, float)
    rng = np.random.default_rng(seed)
    means = rng.choice(x, size=(resamples, len(x)), replace=True).mean(1)
    return float(x.mean()), float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))
