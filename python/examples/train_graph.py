"""Trains a team policy on the room graph with PyTorch: A2C over the batched API.

One network, shared by the three agents, maps an agent's observation (its
rows of the graph, its agent row, its one-hot index) to a masked categorical
over its actions and a value. ``usar.VecGraphEnv`` steps E environments of the
left region per call; every agent of every environment is one sample. The
agents learn from the team reward (``--reward team``, the default) or each
from its own (``--reward own``: ``VecGraphEnv.agent_rewards`` under the
config's ``agent_rewards="own"``, the thesis's per-agent rewards).
Advantages are n-step returns with GAE.

The untrained and the trained policy are evaluated on the same fixed
episodes (evaluation seed, one episode per environment), sampling their
actions: mean M1 and team return with a 95% interval (1.96 standard errors).

Run: ``python python/examples/train_graph.py [--updates U] [--envs E] ...``
(needs ``pip install -r python/requirements-examples.txt``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from torch import nn

import usar


def agent_obs(v: usar.VecGraphEnv) -> torch.Tensor:
    """Every agent's flat observation, float32 (E, N, D), as ``GraphEnv`` gives it."""
    e, n = v.n_envs, v.n_agents
    o = v.obs
    return torch.from_numpy(
        np.concatenate([o["graph"].reshape(e, n, -1), o["agent"], o["agent_id"]], axis=-1)
    )


class Policy(nn.Module):
    """A masked categorical policy and a value head on a shared MLP."""

    def __init__(self, obs_dim: int, n_actions: int, hidden: int = 128) -> None:
        super().__init__()
        self.body = nn.Sequential(nn.Linear(obs_dim, hidden), nn.Tanh(), nn.Linear(hidden, hidden), nn.Tanh())
        self.pi = nn.Linear(hidden, n_actions)
        self.v = nn.Linear(hidden, 1)

    def forward(self, obs: torch.Tensor, mask: torch.Tensor):
        h = self.body(obs)
        logits = self.pi(h).masked_fill(mask == 0, -1e9)
        return torch.distributions.Categorical(logits=logits), self.v(h).squeeze(-1)


def env_kwargs(args) -> dict:
    return {"region": args.region, "max_steps": args.max_steps, "agent_rewards": "own"}


@torch.no_grad()
def evaluate(policy: Policy, args) -> tuple[np.ndarray, np.ndarray]:
    """M1 and team return of one episode in each of ``args.eval_episodes``
    environments (seed ``args.eval_seed``: episode seeds
    ``child_seed(child_seed(eval_seed, i), 0)``), actions sampled."""
    v = usar.VecGraphEnv(n_envs=args.eval_episodes, seed=args.eval_seed, **env_kwargs(args))
    gen = torch.Generator().manual_seed(args.eval_seed)
    m1 = np.full(v.n_envs, -1.0)
    ret = np.full(v.n_envs, np.nan)
    while (m1 < 0).any():
        dist, _ = policy(agent_obs(v), torch.from_numpy(v.masks))
        acts = torch.multinomial(dist.probs.reshape(-1, v.n_actions), 1, generator=gen)
        _, _, dones, _ = v.step(acts.reshape(v.n_envs, v.n_agents).numpy().astype(np.uint32))
        for i in np.flatnonzero(dones):
            if m1[i] < 0:  # the first episode only; later ones are ignored
                s = v.finished(i)
                m1[i], ret[i] = s["m1"], s["total_reward"]
    return m1, ret


def train(policy: Policy, args, log=print) -> list[tuple[int, float]]:
    """``args.updates`` A2C updates, each on ``args.rollout`` steps of ``args.envs``
    environments (seed ``args.seed``). Returns (update, mean M1 of the training
    episodes that ended since the previous entry) every ``args.log_every`` updates."""
    v = usar.VecGraphEnv(n_envs=args.envs, seed=args.seed, **env_kwargs(args))
    opt = torch.optim.Adam(policy.parameters(), lr=args.lr)
    obs, mask = agent_obs(v), torch.from_numpy(v.masks.copy())
    n = v.n_agents
    done_m1: list[float] = []
    history: list[tuple[int, float]] = []
    for update in range(args.updates):
        logps, values, ents, rewards, dones = [], [], [], [], []
        for _ in range(args.rollout):
            dist, value = policy(obs, mask)
            act = dist.sample()
            _, r, d, _ = v.step(act.numpy().astype(np.uint32))
            if args.reward == "own":
                r = v.agent_rewards  # (E, N)
            else:
                r = np.repeat(r[:, None], n, axis=1)
            logps.append(dist.log_prob(act))
            values.append(value)
            ents.append(dist.entropy())
            # Scaled (a copy: the batch's buffers change at the next step); an
            # episode's end cuts the return.
            rewards.append(torch.from_numpy(r / args.reward_scale).float())
            dones.append(torch.from_numpy(d.astype(np.float32))[:, None].expand(-1, n))
            done_m1 += [v.finished(i)["m1"] for i in np.flatnonzero(d)]
            obs, mask = agent_obs(v), torch.from_numpy(v.masks.copy())
        with torch.no_grad():
            _, next_value = policy(obs, mask)
        adv, gae = [], torch.zeros_like(next_value)
        for t in reversed(range(args.rollout)):
            nv = next_value if t == args.rollout - 1 else values[t + 1].detach()
            delta = rewards[t] + args.gamma * nv * (1 - dones[t]) - values[t].detach()
            gae = delta + args.gamma * args.lam * (1 - dones[t]) * gae
            adv.append(gae)
        adv = torch.stack(adv[::-1])
        values_t = torch.stack(values)
        returns = adv + values_t.detach()
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        loss = (
            -(torch.stack(logps) * adv).mean()
            + args.value_coef * (returns - values_t).pow(2).mean()
            - args.entropy_coef * torch.stack(ents).mean()
        )
        opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(policy.parameters(), args.max_grad_norm)
        opt.step()
        if (update + 1) % args.log_every == 0 and done_m1:
            history.append((update + 1, float(np.mean(done_m1))))
            if log:
                log(f"update {update + 1}: mean M1 of the {len(done_m1)} training episodes ended since the last line {history[-1][1]:.1f}")
            done_m1 = []
    return history


def interval(x: np.ndarray) -> str:
    return f"{x.mean():.1f} ± {1.96 * x.std(ddof=1) / np.sqrt(len(x)):.1f}"


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--region", default="left")
    p.add_argument("--max-steps", type=int, default=400)
    p.add_argument("--envs", type=int, default=128)
    p.add_argument("--rollout", type=int, default=16)
    p.add_argument("--updates", type=int, default=500)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--lam", type=float, default=0.95)
    p.add_argument("--entropy-coef", type=float, default=0.01)
    p.add_argument("--value-coef", type=float, default=0.5)
    p.add_argument("--max-grad-norm", type=float, default=0.5)
    p.add_argument("--reward", choices=["team", "own"], default="team", help="what each agent learns from")
    p.add_argument("--reward-scale", type=float, default=10.0)
    p.add_argument("--seed", type=int, default=0, help="training environments' and torch's seed")
    p.add_argument("--eval-seed", type=int, default=1_000_000)
    p.add_argument("--eval-episodes", type=int, default=100)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--log-every", type=int, default=50)
    return p.parse_args(argv)


def main(argv=None) -> None:
    args = parse_args(argv)
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    probe = usar.VecGraphEnv(n_envs=1, **env_kwargs(args))
    policy = Policy(agent_obs(probe).shape[-1], probe.n_actions)
    t0 = time.perf_counter()
    m1, ret = evaluate(policy, args)
    print(f"untrained: M1 {interval(m1)}, team return {interval(ret)} ({len(m1)} episodes, eval seed {args.eval_seed})")
    t1 = time.perf_counter()
    train(policy, args)
    t2 = time.perf_counter()
    m1, ret = evaluate(policy, args)
    print(f"trained:   M1 {interval(m1)}, team return {interval(ret)} ({len(m1)} episodes, eval seed {args.eval_seed})")
    steps = args.updates * args.rollout * args.envs
    print(f"{args.updates} updates, {steps} joint steps, training {t2 - t1:.0f} s, total {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
