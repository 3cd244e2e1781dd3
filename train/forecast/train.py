"""One training run: a model, a kind (long or short), training and validation sets,
a wall-clock budget and a seed. Writes the weights and a metrics JSON with the
RMSE curves against training time.

    python -m forecast.train --arch transformer --kind long \
        --train data/forecast/dh.npz --val data/forecast/dvh.npz \
        --budget 300 --seed 1 --out train/forecast/runs/long-transformer-dh

Training time is wall-clock time spent in optimizer steps (evaluation pauses
are not counted), which is what the thesis plots: the compared models run
concurrently on the same CPU, so a model that needs more compute per example
or more examples per epoch pays for it in time, not in epochs.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from . import data
from .models import build, parameter_count

TRAIN_EVAL_MISSIONS = 256  # training RMSE is measured on a fixed subset of this size


def rmse_per_window(model, x: np.ndarray, y: np.ndarray, batch: int = 256) -> np.ndarray:
    """Validation RMSE at each window, [90], in points."""
    model.eval()
    sq = np.zeros(y.shape[1], np.float64)
    with torch.no_grad():
        for i in range(0, len(x), batch):
            p = model(torch.from_numpy(x[i : i + batch])).numpy()
            sq += ((p - y[i : i + batch]) ** 2).sum(axis=0)
    model.train()
    return np.sqrt(sq / len(x))


def summary(per_window: np.ndarray) -> dict:
    return {
        "rmse_all": float(np.sqrt((per_window**2).mean())),
        "rmse_final": float(per_window[-1]),
    }


def train(args) -> dict:
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(args.seed)

    sets = [data.load(p) for p in args.train]
    tr = sets[0] if len(sets) == 1 else data.concat("+".join(s.name for s in sets), *sets)
    va = data.load(args.val)
    xt, yt = tr.x, tr.targets(args.kind).astype(np.float32)
    xv, yv = va.x, va.targets(args.kind).astype(np.float32)

    model = build(args.arch)
    rows = tr.rows()
    model.set_normalization(rows.mean(0), rows.std(0), yt.mean(), yt.std())
    opt = torch.optim.Adam(model.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    y_std = float(model.y_std)

    sub = rng.choice(len(xt), size=min(TRAIN_EVAL_MISSIONS, len(xt)), replace=False)
    sub.sort()
    xs, ys = xt[sub], yt[sub]
    xt_t, yt_t = torch.from_numpy(xt), torch.from_numpy(yt)

    curve = []

    def evaluate(t: float, steps: int, epochs: float) -> None:
        v, r = rmse_per_window(model, xv, yv), rmse_per_window(model, xs, ys)
        point = {"time_s": round(t, 3), "steps": steps, "epochs": round(epochs, 3)}
        point.update({f"val_{k}": val for k, val in summary(v).items()})
        point.update({f"train_{k}": val for k, val in summary(r).items()})
        curve.append(point)

    eval_every = args.budget / args.eval_points
    steps, seen, trained, next_eval = 0, 0, 0.0, 0.0
    started = time.time()
    order, pos = rng.permutation(len(xt)), 0
    model.train()
    while True:
        if trained >= next_eval:
            evaluate(trained, steps, seen / len(xt))
            next_eval += eval_every
        if trained >= args.budget:
            break
        t0 = time.perf_counter()
        if pos >= len(order):
            order, pos = rng.permutation(len(xt)), 0
        idx = torch.from_numpy(order[pos : pos + args.batch])
        pos += args.batch
        seen += len(idx)
        pred = model(xt_t[idx])
        # Mean squared error over every window, in units of the target's spread.
        loss = (((pred - yt_t[idx]) / y_std) ** 2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        steps += 1
        trained += time.perf_counter() - t0
    per_window = rmse_per_window(model, xv, yv)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    torch.save(model.state_dict(), out / "model.pt")
    metrics = {
        "arch": args.arch,
        "architecture": model.architecture,
        "kind": args.kind,
        "parameters": parameter_count(model),
        "train": {"name": tr.name, "missions": len(tr), "files": [str(p) for p in args.train],
                  "seeds": tr.seeds()},
        "val": {"name": va.name, "missions": len(va), "file": str(args.val), "seeds": va.seeds()},
        "seed": args.seed,
        "budget_s": args.budget,
        "threads": args.threads,
        "batch": args.batch,
        "lr": args.lr,
        "weight_decay": args.weight_decay,
        "steps": steps,
        "epochs": round(seen / len(xt), 3),
        "wall_s": round(time.time() - started, 1),
        "final": {f"val_{k}": v for k, v in summary(per_window).items()},
        "val_rmse_per_window": [float(v) for v in per_window],
        "curve": curve,
        "torch_version": torch.__version__,
    }
    metrics["final"].update({f"train_{k}": v for k, v in summary(rmse_per_window(model, xs, ys)).items()})
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1) + "\n")
    return metrics


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--arch", choices=["transformer", "mlp"], required=True)
    p.add_argument("--kind", choices=["long", "short"], required=True)
    p.add_argument("--train", nargs="+", required=True, help="npz files (several are concatenated)")
    p.add_argument("--val", required=True, help="npz file")
    p.add_argument("--budget", type=float, required=True, help="seconds of training")
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--weight-decay", type=float, default=0.0)
    p.add_argument("--eval-points", type=int, default=60)
    return p


def main() -> None:
    m = train(parser().parse_args())
    f = m["final"]
    print(json.dumps({"out": m["train"]["name"], "arch": m["arch"], "kind": m["kind"], "steps": m["steps"],
                      "val_rmse_all": round(f["val_rmse_all"], 2), "val_rmse_final": round(f["val_rmse_final"], 2)}))


if __name__ == "__main__":
    main()
