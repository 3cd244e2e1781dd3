"""Trains the advisor's gate: from a candidate's input (`gate_input`: the
features of the step, its type, its receiver's role) to the expected change
of the final team score M1.

    python -m advisor.train --data data/advisor/gate.npz --out advisor/runs/gate \
        --results advisor/results --seed 1

A share of the episodes (`--val-fraction`, chosen with `--split-seed`) is
held out whole for validation. The input and gain normalization are fixed
from the training split before training; the model is trained for a fixed
number of epochs (nothing is selected on the validation episodes, so their
figures are honest) with Adam and a Huber (or MSE) loss on the normalized
gain. Writes `model.pt` and `metrics.json` into `--out`, and with
`--results` the report `gate.json` and `gate.md` there.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from . import data, evaluate
from .model import GateMLP, parameter_count


def predict(model: GateMLP, x: np.ndarray, batch: int = 4096) -> np.ndarray:
    model.eval()
    out = []
    with torch.no_grad():
        for i in range(0, len(x), batch):
            out.append(model(torch.from_numpy(x[i : i + batch])).numpy())
    return np.concatenate(out) if out else np.zeros(0, np.float32)


def train(args) -> dict:
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(args.seed)
    started = time.time()

    c = data.load(args.data)
    tr, va = data.split_by_episode(c, args.val_fraction, args.split_seed)
    xt, yt = c.x[tr], c.gain[tr]
    xv, yv = c.x[va], c.gain[va]

    model = GateMLP(args.hidden)
    model.set_normalization(xt.mean(0), xt.std(0), yt.mean(), yt.std())
    opt = torch.optim.Adam(model.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    if args.loss == "huber":
        loss_fn = torch.nn.HuberLoss(delta=args.huber_delta)
    else:
        loss_fn = torch.nn.MSELoss()
    y_mean, y_std = float(model.y_mean), float(model.y_std)
    xt_t = torch.from_numpy(xt)
    zt_t = torch.from_numpy(((yt - y_mean) / y_std).astype(np.float32))

    curve = []
    steps = 0
    for epoch in range(args.epochs):
        model.train()
        order = torch.from_numpy(rng.permutation(len(xt)))
        total = 0.0
        for i in range(0, len(order), args.batch):
            idx = order[i : i + args.batch]
            loss = loss_fn(model.normalized(xt_t[idx]), zt_t[idx])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
            steps += 1
        curve.append({
            "epoch": epoch + 1,
            "train_loss": total / len(xt),
            "val_rmse": evaluate.rmse(predict(model, xv), yv),
        })

    pv, pt = predict(model, xv), predict(model, xt)
    keys = c.episode_keys()
    result = {
        "architecture": model.architecture,
        "parameters": parameter_count(model),
        "hidden": args.hidden,
        "seed": args.seed,
        "split": {
            "by": "episode",
            "seed": args.split_seed,
            "val_fraction": args.val_fraction,
            "train_episodes": int(len(np.unique(keys[tr]))),
            "val_episodes": int(len(np.unique(keys[va]))),
            "train_candidates": int(len(tr)),
            "val_candidates": int(len(va)),
        },
        "data": data.summary(c),
        "input_names": c.input_names,
        "loss": args.loss if args.loss == "mse" else f"huber (delta {args.huber_delta:g} gain spreads)",
        "epochs": args.epochs,
        "steps": steps,
        "batch": args.batch,
        "lr": args.lr,
        "weight_decay": args.weight_decay,
        "threads": args.threads,
        "normalization": {"gain_mean": y_mean, "gain_std": y_std},
        "validation": evaluate.metrics(pv, yv, c.gain_seeds[va], float(yt.mean())),
        "train_metrics": evaluate.metrics(pt, yt, c.gain_seeds[tr], float(yt.mean())),
        "decisions": evaluate.decisions(pv, yv),
        "per_type": evaluate.per_type(pv, yv, c.types()[va], c.type_names),
        "curve": curve,
        "wall_s": round(time.time() - started, 1),
        "torch_version": torch.__version__,
    }

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    torch.save(model.state_dict(), out / "model.pt")
    (out / "metrics.json").write_text(json.dumps(result, indent=1) + "\n")
    if args.results:
        res = Path(args.results)
        res.mkdir(parents=True, exist_ok=True)
        report = {k: v for k, v in result.items() if k != "wall_s"}
        (res / "gate.json").write_text(json.dumps(report, indent=1) + "\n")
        (res / "gate.md").write_text(evaluate.markdown(result))
    return result


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, help="gate.npz (its manifest beside it)")
    p.add_argument("--out", required=True, help="run directory: model.pt, metrics.json")
    p.add_argument("--results", help="directory for the report gate.json and gate.md")
    p.add_argument("--seed", type=int, required=True, help="torch and shuffling")
    p.add_argument("--split-seed", type=int, default=0, help="which episodes are held out")
    p.add_argument("--val-fraction", type=float, default=0.2)
    p.add_argument("--epochs", type=int, default=60)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--weight-decay", type=float, default=1e-4)
    p.add_argument("--loss", choices=["huber", "mse"], default="huber")
    p.add_argument("--huber-delta", type=float, default=1.0, help="in units of the gain's spread")
    p.add_argument("--hidden", type=int, default=64)
    p.add_argument("--threads", type=int, default=1)
    return p


def main() -> None:
    r = train(parser().parse_args())
    v, d = r["validation"], r["decisions"]
    print(json.dumps({
        "val_rmse": round(v["rmse"], 3), "val_rmse_constant": round(v["rmse_constant_baseline"], 3),
        "pearson": v["pearson"], "delivered": d["delivered"], "held_back": d["held_back"],
    }))


if __name__ == "__main__":
    main()
