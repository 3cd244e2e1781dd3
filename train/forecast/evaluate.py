"""Validation RMSE of trained runs with bootstrap confidence intervals over
validation missions, and paired differences between runs validated on the
same missions (the comparisons of figures 5.6–5.10). `forecast.experiments`
calls it after each design (and alone with `--evaluate-only`).

A resample draws validation missions with replacement (seed 0, 4000
resamples); the interval is the 2.5th to 97.5th percentile of the RMSE over
the resampled missions. One training seed: the intervals are over the
validation missions, not over training runs.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from . import data
from .models import build

RESAMPLES = 4000
BOOTSTRAP_SEED = 0


def squared_errors(run: Path, val: data.Missions) -> tuple[np.ndarray, dict]:
    """Per-mission, per-window squared errors [M, 90] of the run's final weights on `val`."""
    metrics = json.loads((run / "metrics.json").read_text())
    model = build(metrics["arch"])
    model.load_state_dict(torch.load(run / "model.pt", weights_only=True))
    model.eval()
    with torch.no_grad():
        pred = model(torch.from_numpy(val.x)).numpy()
    return (pred - val.targets(metrics["kind"])) ** 2, metrics


def _stats(sq: np.ndarray) -> np.ndarray:
    """RMSE over all windows and at the final window of each resample: sq is [R, M, 90]."""
    return np.stack([np.sqrt(sq.mean(axis=(1, 2))), np.sqrt(sq[:, :, -1].mean(axis=1))], axis=1)


def intervals(sq: dict[str, np.ndarray], pairs: list[tuple[str, str]]) -> dict:
    m = next(iter(sq.values())).shape[0]
    idx = np.random.default_rng(BOOTSTRAP_SEED).integers(0, m, size=(RESAMPLES, m))
    out = {"resamples": RESAMPLES, "seed": BOOTSTRAP_SEED, "validation_missions": m, "runs": {}, "pairs": []}
    boot = {}
    for name, s in sq.items():
        point = _stats(s[None])[0]
        boot[name] = _stats(s[idx])
        lo, hi = np.percentile(boot[name], [2.5, 97.5], axis=0)
        out["runs"][name] = {k: {"rmse": round(float(point[i]), 2), "ci95": [round(float(lo[i]), 2), round(float(hi[i]), 2)]}
                             for i, k in enumerate(("all_windows", "final_window"))}
    for a, b in pairs:
        # Paired: the same resampled missions for both runs.
        d = boot[b] - boot[a]
        point = _stats(sq[b][None])[0] - _stats(sq[a][None])[0]
        lo, hi = np.percentile(d, [2.5, 97.5], axis=0)
        out["pairs"].append({"a": a, "b": b, **{k: {"b_minus_a": round(float(point[i]), 2),
                                                     "ci95": [round(float(lo[i]), 2), round(float(hi[i]), 2)]}
                                                 for i, k in enumerate(("all_windows", "final_window"))}})
    return out


def markdown(result: dict) -> str:
    lines = [f"Bootstrap over the {result['validation_missions']} validation missions "
             f"({result['resamples']} resamples, seed {result['seed']}); one training seed.", "",
             "| run | RMSE all windows [95% CI] | RMSE final window [95% CI] |", "|---|---:|---:|"]
    for name, r in result["runs"].items():
        a, f = r["all_windows"], r["final_window"]
        lines.append(f"| {name} | {a['rmse']:.1f} [{a['ci95'][0]:.1f}, {a['ci95'][1]:.1f}] "
                     f"| {f['rmse']:.1f} [{f['ci95'][0]:.1f}, {f['ci95'][1]:.1f}] |")
    lines += ["", "| comparison (b − a) | all windows [95% CI] | final window [95% CI] |", "|---|---:|---:|"]
    for p in result["pairs"]:
        a, f = p["all_windows"], p["final_window"]
        lines.append(f"| {p['b']} − {p['a']} | {a['b_minus_a']:+.1f} [{a['ci95'][0]:+.1f}, {a['ci95'][1]:+.1f}] "
                     f"| {f['b_minus_a']:+.1f} [{f['ci95'][0]:+.1f}, {f['ci95'][1]:+.1f}] |")
    return "\n".join(lines) + "\n"


def evaluate(runs: Path, val: data.Missions, names: list[str], pairs: list[tuple[str, str]]) -> dict:
    sq = {n: squared_errors(runs / n, val)[0] for n in names}
    return intervals(sq, pairs)
