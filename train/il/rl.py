"""Online RL on the grid with the B.2 network: A2C with GAE as in chapter 4
(gamma 0.7, lambda 1, Adam, batches of 200 joint steps: 8 environments x 25
steps), each agent learning from its own reward (``GridEnv``'s rewards), one
network for the three agents with no identity input. With ``--init`` it
fine-tunes a behaviour-cloned policy instead (the thesis's future work,
B.4): the value head is first fitted alone for ``--critic-warmup`` batches,
then both are trained.

Not in the thesis, stated here: rewards / 10, advantages normalized per
batch, value loss weight 0.5, entropy bonus 0.01, gradients clipped at 1.

    python -m il.rl --config fixed-hard --steps 40000 --out il/runs/rl-fixed-hard
    python -m il.rl --config fixed-hard --init il/runs/bc-fixed-hard/model.pt --lr 1e-5 --out il/runs/ft-fixed-hard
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

from .common import CH, COLS, CONFIGS, N_ACTIONS, ROWS, GridNet, entropy_seed, evaluate, summarize


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--config", choices=sorted(CONFIGS), required=True)
    add_a2c_args(p, steps=40_000, eval_every=10_000)
    p.add_argument("--init", type=Path, default=None, help="a behaviour-cloned model.pt to fine-tune")
    p.add_argument("--critic-warmup", type=int, default=50, help="with --init: batches that train only the value")
    p.add_argument("--kind", default=None, help="the run's kind in its metrics (default: ft with --init, else rl)")
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    seed = a.seed if a.seed is not None else entropy_seed()
    torch.manual_seed(seed)
    env_seed, eval_seed = usar.child_seed(seed, 1), usar.child_seed(seed, 2)
    config = usar.grid_config(CONFIGS[a.config])
    net = GridNet()
    if a.init is not None:
        net.load_state_dict(torch.load(a.init, weights_only=True))
    opt = torch.optim.Adam(net.parameters(), lr=a.lr)
    envs = [usar.GridEnv(config=config) for _ in range(a.envs)]
    names = envs[0].possible_agents
    episode = [0] * a.envs
    obs = [e.reset(seed=usar.child_seed(usar.child_seed(env_seed, i), 0))[0] for i, e in enumerate(envs)]

    def stack(obs):
        o = np.stack([[ob[x]["observation"] for x in names] for ob in obs])
        m = np.stack([[ob[x]["action_mask"] for x in names] for ob in obs])
        return torch.from_numpy(o.reshape(-1, ROWS, COLS, CH)), torch.from_numpy(m.reshape(-1, N_ACTIONS))

    a.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    evals, steps, batches = [], 0, 0
    train_scores: list[int] = []

    def do_eval():
        rows = evaluate(net, config, a.eval_episodes, usar.child_seed(eval_seed, len(evals)))
        e = {"steps": steps, "wall_s": round(time.perf_counter() - t0, 1), **summarize(rows, seed=len(evals) + 1)}
        evals.append(e)
        tag = a.kind or ("ft" if a.init else "rl")
        print(f"[{tag} {a.config}] {steps} steps: M1 {e['m1']['mean']:.1f} [{e['m1']['lo']:.1f}, {e['m1']['hi']:.1f}], "
              f"reward {e['reward']['mean']:.1f}, rubble {e['rubble_cleared']['mean']:.1f} ({e['wall_s']} s)", flush=True)

    do_eval()
    o, m = stack(obs)
    while steps < a.steps:
        logps, values, ents, rewards, dones = [], [], [], [], []
        for _ in range(a.rollout):
            logits, value = net(o)
            dist = torch.distributions.Categorical(logits=logits.masked_fill(m == 0, -1e9))
            act = dist.sample()
            acts = act.reshape(a.envs, 3).numpy()
            r = np.zeros((a.envs, 3), np.float32)
            d = np.zeros((a.envs, 3), np.float32)
            for i, e in enumerate(envs):
                obs[i], rw, _, _, _ = e.step(dict(zip(names, acts[i].tolist())))
                r[i] = [rw[x] for x in names]
                if not e.agents:
                    d[i] = 1
                    train_scores.append(e.score)
                    episode[i] += 1
                    obs[i] = e.reset(seed=usar.child_seed(usar.child_seed(env_seed, i), episode[i]))[0]
            logps.append(dist.log_prob(act))
            values.append(value)
            ents.append(dist.entropy())
            rewards.append(torch.from_numpy(r.reshape(-1) / a.reward_scale))
            dones.append(torch.from_numpy(d.reshape(-1)))
            o, m = stack(obs)
            steps += a.envs
        with torch.no_grad():
            _, next_value = net(o)
        adv, gae = [], torch.zeros_like(next_value)
        for t in reversed(range(a.rollout)):
            nv = next_value if t == a.rollout - 1 else values[t + 1].detach()
            delta = rewards[t] + a.gamma * nv * (1 - dones[t]) - values[t].detach()
            gae = delta + a.gamma * a.lam * (1 - dones[t]) * gae
            adv.append(gae)
        adv = torch.stack(adv[::-1])
        values_t = torch.stack(values)
        returns = adv + values_t.detach()
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        value_loss = a.value_coef * (returns - values_t).pow(2).mean()
        if a.init is not None and batches < a.critic_warmup:
            loss = value_loss
        else:
            loss = -(torch.stack(logps) * adv).mean() + value_loss - a.entropy_coef * torch.stack(ents).mean()
        opt.zero_grad()
        loss.backward()
        if a.init is not None and batches < a.critic_warmup:
            for prm in [q for name, q in net.named_parameters() if not name.startswith("v.")]:
                prm.grad = None
        torch.nn.utils.clip_grad_norm_(net.parameters(), a.max_grad_norm)
        opt.step()
        batches += 1
        per = a.envs * a.rollout
        if steps // a.eval_every != (steps - per) // a.eval_every or steps >= a.steps:
            do_eval()
    metrics = {"kind": a.kind or ("ft" if a.init else "rl"), "config_name": a.config, "config": config, "seed": seed,
               "env_seed": env_seed, "eval_seed": eval_seed, "steps": steps, "batches": batches,
               "wall_s": round(time.perf_counter() - t0, 1), "args": {k: str(v) for k, v in vars(a).items()},
               "train_episodes": len(train_scores), "evals": evals}
    (a.out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    torch.save(net.state_dict(), a.out / "model.pt")
    print(f"[{metrics['kind']} {a.config}] done: {steps} steps in {metrics['wall_s']:.0f} s, seed {seed}")


if __name__ == "__main__":
    main()
