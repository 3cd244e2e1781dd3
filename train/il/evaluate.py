"""A longer evaluation of a trained grid policy: ``--episodes`` fresh episodes
of its configuration with actions sampled from the masked policy, and the
same episodes with argmax actions; 95% intervals bootstrapped from
``--resamples`` resamples. Written to RUN/eval.json (the export quotes it).

    python -m il.evaluate --run il/runs/bc-long-fixed-soft --episodes 50
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

import usar
from shared import entropy_seed

from .common import METRICS, GridNet, evaluate


def interval(x, resamples: int, seed: int) -> dict:
    x = np.asarray(x, float)
    means = np.random.default_rng(seed).choice(x, size=(resamples, len(x)), replace=True).mean(1)
    return {"mean": float(x.mean()), "lo": float(np.percentile(means, 2.5)), "hi": float(np.percentile(means, 97.5))}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run", type=Path, required=True)
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--resamples", type=int, default=1000)
    p.add_argument("--seed", type=int, default=None, help="default: drawn from the OS entropy")
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    seed = a.seed if a.seed is not None else entropy_seed()
    m = json.loads((a.run / "metrics.json").read_text())
    net = GridNet()
    net.load_state_dict(torch.load(a.run / "model.pt", weights_only=True))
    net.eval()
    out = {"run": str(a.run), "config_name": m["config_name"], "episodes": a.episodes, "seed": seed,
           "episode_seeds": "child_seed(seed, k)", "resamples": a.resamples}
    for mode, greedy in (("sampled", False), ("greedy", True)):
        t0 = time.perf_counter()
        rows = evaluate(net, m["config"], a.episodes, seed, greedy=greedy)
        out[mode] = {k: interval([r[k] for r in rows], a.resamples, usar.child_seed(seed, 7)) for k in METRICS}
        out[mode]["m1_per_episode"] = [r["m1"] for r in rows]
        out[mode]["wall_s"] = round(time.perf_counter() - t0, 1)
        s = out[mode]["m1"]
        print(f"[eval {a.run.name}] {mode}: M1 {s['mean']:.1f} [{s['lo']:.1f}, {s['hi']:.1f}] over {a.episodes} episodes", flush=True)
    (a.run / "eval.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
