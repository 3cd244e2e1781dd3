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
the larger step is used, and stated in docs/learning.md); with ``--lr-end``
the step decays from ``--lr`` to it over the run (cosine). With ``--init``
the run continues an earlier one: the held-out episodes are the earlier
run's (its split seed), so the validation never sees a trained-on episode,
and the curve is appended to the earlier run's. At the end the policy is
also evaluated with greedy (argmax) actions on the last evaluation's
episodes (``greedy`` in metrics.json).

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
    p.add_argument("--lr-end", type=float, default=None, help="cosine decay of the step to this (default: constant)")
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
    prior = json.loads((a.init.parent / "metrics.json").read_text()) if a.init is not None else None
    # The first run's split (its seed's first draw), kept by every continuation.
    split_seed = prior.get("split_seed", prior["seed"]) if prior else seed
    perm = np.random.default_rng(split_seed).permutation(n)
    if prior is None:
        rng.permutation(n)  # (the same draws as before continuations existed)
    n_val = max(1, n // 20)
    val_idx, train_idx = perm[:n_val], perm[n_val:]
    vo, va, vm = samples(config, seeds, actions, val_idx[:5])  # 6000 pairs: validation stays cheap
    vo, va, vm = torch.from_numpy(vo), torch.from_numpy(va), torch.from_numpy(vm)
    net = GridNet()
    if a.init is not None:
        net.load_state_dict(torch.load(a.init, weights_only=True))
    opt = torch.optim.Adam(net.parameters(), lr=a.lr)
    lr_end = a.lr if a.lr_end is None else a.lr_end
    a.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    evals, upd, seen = [], 0, 0
    run_loss = []  # the training NLL and accuracy since the last evaluation

    def validate():
        with torch.no_grad():
            lg = torch.cat([masked_logits(net, vo[i : i + 2000], vm[i : i + 2000], va[i : i + 2000]) for i in range(0, len(vo), 2000)])
            return float(F.cross_entropy(lg, va)), float((lg.argmax(-1) == va).float().mean())

    def do_eval():
        rows = evaluate(net, config, a.eval_episodes, usar.child_seed(eval_seed, len(evals)))
        nll, acc = validate()
        tr = np.mean(run_loss, 0) if run_loss else [float("nan")] * 2
        run_loss.clear()
        e = {"updates": upd, "samples": seen, "wall_s": round(time.perf_counter() - t0, 1), "val_nll": nll,
             "val_acc": acc, "train_nll": float(tr[0]), "train_acc": float(tr[1]),
             "lr": opt.param_groups[0]["lr"], **summarize(rows, seed=len(evals) + 1)}
        evals.append(e)
        torch.save(net.state_dict(), a.out / "checkpoint.pt")  # a stopped run leaves its last evaluated policy
        (a.out / "progress.json").write_text(json.dumps({"seed": seed, "split_seed": split_seed, "evals": evals}, indent=1))
        print(f"[{a.kind} {a.config}] {upd} updates: train NLL {e['train_nll']:.3f} acc {e['train_acc']:.3f}, val NLL {nll:.3f} acc {acc:.3f}, M1 {e['m1']['mean']:.1f} "
              f"[{e['m1']['lo']:.1f}, {e['m1']['hi']:.1f}] ({e['wall_s']} s)", flush=True)

    while upd < a.updates:  # (the untrained policy's point is the RL runs' first)
        o, ac, m = samples(config, seeds, actions, rng.choice(train_idx, a.chunk, replace=False))
        order = rng.permutation(len(o))
        for s in range(0, len(order) - a.batch + 1, a.batch):
            b = order[s : s + a.batch]
            tgt = torch.from_numpy(ac[b])
            lg = masked_logits(net, torch.from_numpy(o[b]), torch.from_numpy(m[b]), tgt)
            loss = F.cross_entropy(lg, tgt)  # eq. 5.2
            for g in opt.param_groups:
                g["lr"] = lr_end + 0.5 * (a.lr - lr_end) * (1 + np.cos(np.pi * upd / a.updates))
            opt.zero_grad()
            loss.backward()
            opt.step()
            run_loss.append((loss.item(), (lg.argmax(-1) == tgt).float().mean().item()))
            upd += 1
            seen += len(b)
            if upd % a.eval_every == 0 or upd == a.updates:
                do_eval()
            if upd >= a.updates:
                break
    g_seed = usar.child_seed(eval_seed, len(evals) - 1)  # the last evaluation's episodes, argmax actions
    greedy = {"eval_seed": g_seed, "episodes": a.eval_episodes,
              **summarize(evaluate(net, config, a.eval_episodes, g_seed, greedy=True), seed=len(evals))}
    print(f"[{a.kind} {a.config}] greedy: M1 {greedy['m1']['mean']:.1f} [{greedy['m1']['lo']:.1f}, {greedy['m1']['hi']:.1f}]", flush=True)
    run_updates, run_samples = upd, seen
    if prior is not None:  # the curve continues the earlier run's
        for e in evals:
            e["updates"] += prior["updates"]
            e["samples"] += prior["samples"]
        evals = prior["evals"] + evals
        upd, seen = upd + prior["updates"], seen + prior["samples"]
    metrics = {"kind": a.kind, "init": str(a.init) if a.init else None, "config_name": a.config, "config": config, "seed": seed, "eval_seed": eval_seed,
               "split_seed": split_seed, "data_seed": meta["seed"], "data_episodes": n, "val_episodes": int(n_val), "updates": upd,
               "samples": seen, "run_updates": run_updates, "run_samples": run_samples,
               "wall_s": round(time.perf_counter() - t0, 1), "args": {k: str(v) for k, v in vars(a).items()},
               "prior": {k: prior[k] for k in ("kind", "seed", "updates", "samples", "wall_s") if k in prior} if prior else None,
               "expert_mean": meta["expert_mean"], "evals": evals, "greedy": greedy}
    (a.out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    torch.save(net.state_dict(), a.out / "model.pt")
    print(f"[{a.kind} {a.config}] done: {upd} updates, {seen} samples in {metrics['wall_s']:.0f} s, seed {seed}")


if __name__ == "__main__":
    main()
