"""A2C with GAE for the graph-attention actor-critic and its variants
(thesis section 4.2, table B.1), on ``usar.VecGraphEnv``.

Hyperparameters of table B.1 unless given: gamma 0.7, GAE lambda 1, Adam at
1e-4, batches of 200 joint steps (8 environments x 25 steps; the LSTM is
unrolled over the 25 steps and its state carried, detached, between
batches), per-agent rewards (eq. 4.13, ``agent_rewards: own``). Not in the
thesis, stated here: rewards / 10, advantages normalized per batch, value
loss weight 0.5, entropy bonus 0.01, gradients clipped at norm 1.

Every ``--eval-every`` joint steps: 10 evaluation episodes (fresh episodes
per point), mean and 95% interval bootstrapped from 20 resamples. Seeds come
from the OS entropy unless ``--seed`` is given and are written into the
run's metrics JSON.

    python -m marl.train --region left --comm maxpool --index mask --steps 200000 --out marl/runs/x
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

import usar
from shared import add_a2c_args

from .common import STATS, bootstrap_ci, edges_from_masks, entropy_seed, env_config, evaluate, observe
from .model import GraphActorCritic

METHODS = {
    # name: (communication, agent index)
    "gat": ("maxpool", "mask"),  # the thesis's method
    "commnet": ("commnet", "onehot"),
    "g2anet": ("g2anet", "onehot"),
    "gat-nocomm": ("none", "mask"),  # figure 4.6
    "gat-onehot": ("maxpool", "onehot"),  # figure 4.7
}



def gae(rewards, values, dones, next_value, gamma: float, lam: float) -> torch.Tensor:
    """Generalized advantage estimates (T, ...) of a rollout: rewards, values
    and dones lists of T tensors (dones 1 where the episode ended with that
    step), next_value the value of the state after the last step."""
    adv, g = [], torch.zeros_like(next_value)
    for t in reversed(range(len(rewards))):
        nv = next_value if t == len(rewards) - 1 else values[t + 1].detach()
        delta = rewards[t] + gamma * nv * (1 - dones[t]) - values[t].detach()
        g = delta + gamma * lam * (1 - dones[t]) * g
        adv.append(g)
    return torch.stack(adv[::-1])


def a2c_loss(logps, values, ents, rewards, dones, next_value, args) -> tuple[torch.Tensor, dict]:
    """The A2C loss of one batch: policy gradient on normalized GAE
    advantages, value regression on the GAE returns, an entropy bonus."""
    adv = gae(rewards, values, dones, next_value, args.gamma, args.lam)
    values_t = torch.stack(values)
    returns = adv + values_t.detach()
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    pg = -(torch.stack(logps) * adv).mean()
    vl = (returns - values_t).pow(2).mean()
    ent = torch.stack(ents).mean()
    loss = pg + args.value_coef * vl - args.entropy_coef * ent
    return loss, {"pg": float(pg), "value": float(vl), "entropy": float(ent)}

def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--region", default="left")
    p.add_argument("--method", choices=sorted(METHODS), default="gat")
    add_a2c_args(p, steps=200_000, eval_every=20_000)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", required=True)
    return p.parse_args(argv)


def main(argv=None) -> None:
    args = parse_args(argv)
    torch.set_num_threads(args.threads)
    seed = args.seed if args.seed is not None else entropy_seed()
    torch.manual_seed(seed)
    env_seed, eval_seed = usar.child_seed(seed, 1), usar.child_seed(seed, 2)
    comm, index = METHODS[args.method]
    edges, g = edges_from_masks(args.region)
    v = usar.VecGraphEnv(n_envs=args.envs, seed=env_seed, **env_config(args.region))
    net = GraphActorCritic(torch.from_numpy(edges), g, v.n_agents, v.n_actions, comm=comm, index=index)
    opt = torch.optim.Adam(net.parameters(), lr=args.lr)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    n = v.n_agents
    state = net.initial_state(args.envs)
    obs = observe(v)
    evals, train_m1 = [], []
    t0 = time.perf_counter()
    steps, point = 0, 0

    def do_eval():
        nonlocal point
        rows = evaluate(net, args.region, args.eval_episodes, usar.child_seed(eval_seed, point))
        point += 1
        e = {"steps": steps, "wall_s": round(time.perf_counter() - t0, 1)}
        for k in STATS:
            m, lo, hi = bootstrap_ci([r[k] for r in rows], seed=point)
            e[k] = {"mean": m, "lo": lo, "hi": hi}
        evals.append(e)
        print(f"[{args.region} {args.method}] {steps} steps {e['wall_s']} s: M1 {e['m1']['mean']:.1f} [{e['m1']['lo']:.1f}, {e['m1']['hi']:.1f}]", flush=True)

    do_eval()
    while steps < args.steps:
        state = (state[0].detach(), state[1].detach())
        logps, values, ents, rewards, dones = [], [], [], [], []
        for _ in range(args.rollout):
            dist, value, state = net(*obs, state)
            act = dist.sample()
            _, _, d, _ = v.step(act.numpy().astype(np.uint32))
            logps.append(dist.log_prob(act))
            values.append(value)
            ents.append(dist.entropy())
            rewards.append(torch.from_numpy(v.agent_rewards / args.reward_scale).float())
            df = torch.from_numpy(d.astype(np.float32))[:, None].expand(-1, n)
            dones.append(df)
            train_m1 += [v.finished(i)["m1"] for i in np.flatnonzero(d)]
            keep = (1 - df)[..., None]
            state = (state[0] * keep, state[1] * keep)  # a new episode starts with a fresh memory
            obs = observe(v)
            steps += args.envs
        with torch.no_grad():
            _, next_value, _ = net(*obs, state)
        loss, _ = a2c_loss(logps, values, ents, rewards, dones, next_value, args)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), args.max_grad_norm)
        opt.step()
        if steps // args.eval_every != (steps - args.envs * args.rollout) // args.eval_every or steps >= args.steps:
            do_eval()
    wall = time.perf_counter() - t0
    w_p, w_q = net.attention_by_feature(0)
    w_p2, w_q2 = net.attention_by_feature(len(net.gats) - 1)
    metrics = {
        "region": args.region,
        "method": args.method,
        "comm": comm,
        "index": index,
        "seed": seed,
        "env_seed": env_seed,
        "eval_seed": eval_seed,
        "steps": steps,
        "wall_s": round(wall, 1),
        "args": vars(args),
        "n_params": sum(p.numel() for p in net.parameters()),
        "n_nodes": g,
        "n_edges": int(edges.shape[1] // 2),
        "evals": evals,
        "train_episodes": len(train_m1),
        "train_m1_last100": float(np.mean(train_m1[-100:])) if train_m1 else None,
        "attention": {"w_p": w_p.tolist(), "w_q": w_q.tolist(), "w_p_last": w_p2.tolist(), "w_q_last": w_q2.tolist()},
        "torch": torch.__version__,
    }
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    torch.save(net.state_dict(), out / "model.pt")
    print(f"[{args.region} {args.method}] done: {steps} steps in {wall:.0f} s, seed {seed}")


if __name__ == "__main__":
    main()
