"""Behaviour cloning of the planning agents (thesis eq. 5.2): the B.2 network
trained by negative log-likelihood of each agent's expert action given its
own observation, every agent's (observation, action) pair a sample.

Episodes are re-made from the dataset by replay (``il.common.replay``) in
chunks of ``--chunk`` random training episodes, shuffled within the chunk;
5% of the episodes are held out; the validation NLL and accuracy are taken
on the first 5 of them (6000 pairs). Every
``--eval-every`` updates the policy plays 10 evaluation episodes (sampled
actions) of its configuration; intervals bootstrapped from 20 resamples.

Adam at 1e-3 (table B.2 gives 1e-4; with a budget of a few hundred updates
the larger step is used, and stated in docs/learning.md).

    python -m il.bc --data DIR --config fixed-hard --updates 300 --out il/runs/bc-fixed-hard
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

import usar

from .common import CH, COLS, N_ACTIONS, ROWS, GridNet, entropy_seed, evaluate, replay, summarize


def load(data: Path, name: str):
    z = np.load(data / f"{name}.npz")
    meta = json.loads((data / f"{name}.json").read_text())
    return z, meta


def samples(config, seeds, actions, idx):
    obs, act, msk = [], [], []
    for i in idx:
        o, m, _ = replay(config, int(seeds[i]), actions[i])
        obs.append(o.reshape(-1, ROWS, COLS, CH))
        act.append(actions[i][: len(o)].reshape(-1))
        msk.append(m.reshape(-1, N_ACTIONS))
    return np.concatenate(obs), np.concatenate(act).astype(np.int64), np.concatenate(msk)


def masked_logits(net, obs, mask, target=None):
    """Logits with invalid actions at -1e9; the expert's own action is never
    masked out (a planner's action the mask forbids would make the NLL blow up)."""
    logits, _ = net(obs)
    if target is not None:
        mask = mask.clone()
        mask[torch.arange(len(target)), target] = 1
    return logits.masked_fill(mask == 0, -1e9)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--config", required=True)
    p.add_argument("--updates", type=int, default=1500)
    p.add_argument("--batch", type=int, default=200)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--chunk", type=int, default=16)
    p.add_argument("--eval-every", type=int, default=500)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--init", type=Path, default=None, help="continue from this model.pt (a longer budget)")
    p.add_argument("--kind", default="bc", help="the run's kind in its metrics (bc, bc-long)")
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    seed = a.seed if a.seed is not None else entropy_seed()
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    eval_seed = usar.child_seed(seed, 2)
    z, meta = load(a.data, a.config)
    config = meta["config"]
    seeds, actions = z["seeds"], z["actions"]
    n = len(seeds)
    perm = rng.permutation(n)
    n_val = max(1, n // 20)
    val_idx, train_idx = perm[:n_val], perm[n_val:]
    vo, va, vm = samples(config, seeds, actions, val_idx[:5])  # 6000 pairs: validation stays cheap
    vo, va, vm = torch.from_numpy(vo), torch.from_numpy(va), torch.from_numpy(vm)
    net = GridNet()
    prior = None
    if a.init is not None:
        net.load_state_dict(torch.load(a.init, weights_only=True))
        prior = json.loads((a.init.parent / "metrics.json").read_text())
    opt = torch.optim.Adam(net.parameters(), lr=a.lr)
    a.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    evals, upd, seen = [], 0, 0

    def validate():
        with torch.no_grad():
            lg = torch.cat([masked_logits(net, vo[i : i + 2000], vm[i : i + 2000], va[i : i + 2000]) for i in range(0, len(vo), 2000)])
            return float(F.cross_entropy(lg, va)), float((lg.argmax(-1) == va).float().mean())

    def do_eval():
        rows = evaluate(net, config, a.eval_episodes, usar.child_seed(eval_seed, len(evals)))
        nll, acc = validate()
        e = {"updates": upd, "samples": seen, "wall_s": round(time.perf_counter() - t0, 1), "val_nll": nll,
             "val_acc": acc, **summarize(rows, seed=len(evals) + 1)}
        evals.append(e)
        print(f"[{a.kind} {a.config}] {upd} updates: val NLL {nll:.3f} acc {acc:.3f}, M1 {e['m1']['mean']:.1f} "
              f"[{e['m1']['lo']:.1f}, {e['m1']['hi']:.1f}] ({e['wall_s']} s)", flush=True)

    while upd < a.updates:  # (the untrained policy's point is the RL runs' first)
        o, ac, m = samples(config, seeds, actions, rng.choice(train_idx, a.chunk, replace=False))
        order = rng.permutation(len(o))
        for s in range(0, len(order) - a.batch + 1, a.batch):
            b = order[s : s + a.batch]
            tgt = torch.from_numpy(ac[b])
            lg = masked_logits(net, torch.from_numpy(o[b]), torch.from_numpy(m[b]), tgt)
            loss = F.cross_entropy(lg, tgt)  # eq. 5.2
            opt.zero_grad()
            loss.backward()
            opt.step()
            upd += 1
            seen += len(b)
            if upd % a.eval_every == 0 or upd == a.updates:
                do_eval()
            if upd >= a.updates:
                break
    if prior is not None:  # the curve continues the earlier run's
        for e in evals:
            e["updates"] += prior["updates"]
            e["samples"] += prior["samples"]
        evals = prior["evals"] + evals
        upd, seen = upd + prior["updates"], seen + prior["samples"]
    metrics = {"kind": a.kind, "init": str(a.init) if a.init else None, "config_name": a.config, "config": config, "seed": seed, "eval_seed": eval_seed,
               "data_seed": meta["seed"], "data_episodes": n, "val_episodes": int(n_val), "updates": upd,
               "samples": seen, "wall_s": round(time.perf_counter() - t0, 1), "args": {k: str(v) for k, v in vars(a).items()},
               "expert_mean": meta["expert_mean"], "evals": evals}
    (a.out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    torch.save(net.state_dict(), a.out / "model.pt")
    print(f"[{a.kind} {a.config}] done: {upd} updates, {seen} samples in {metrics['wall_s']:.0f} s, seed {seed}")


if __name__ == "__main__":
    main()
