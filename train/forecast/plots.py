"""PNG figures: RMSE against training time, and the calibration histograms."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import data  # noqa: E402

STANDIN = "stand-ins: no human data yet"
COLORS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]


def curves(runs: list[tuple[str, Path]], title: str, out: Path) -> None:
    """RMSE (train dashed, validation solid) against training time, all windows and final window."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharex=True)
    for (label, run), color in zip(runs, COLORS):
        m = json.loads((run / "metrics.json").read_text())
        t = [p["time_s"] / 60 for p in m["curve"]]
        for ax, key in zip(axes, ["rmse_all", "rmse_final"]):
            ax.plot(t, [p[f"val_{key}"] for p in m["curve"]], color=color, label=f"{label} validation")
            ax.plot(t, [p[f"train_{key}"] for p in m["curve"]], color=color, ls="--", alpha=0.7,
                    label=f"{label} train")
    val = m["val"]["name"]
    axes[0].set_title(f"RMSE over all 90 windows (validation: {val})")
    axes[1].set_title("RMSE at the final window")
    for ax in axes:
        ax.set_xlabel("training time (min, models trained concurrently)")
        ax.set_ylabel("RMSE (M1 points)")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7)
    fig.suptitle(f"{title} ({STANDIN})", fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    plt.close(fig)


def calibration(sets: list[tuple[str, data.Missions]], out: Path) -> None:
    """Per-feature histograms of window-end rows, the sets overlaid; plus M1 per window and final."""
    panels = [(name, lambda s, i=i: s.rows()[:, i]) for i, name in enumerate(data.FEATURE_NAMES)]
    panels.append(("m1 (window ends)", lambda s: s.m1.reshape(-1)))
    panels.append(("m1_final", lambda s: s.m1_final))
    fig, axes = plt.subplots(4, 5, figsize=(16, 11))
    for ax, (name, get) in zip(axes.flat, panels):
        values = [get(s) for _, s in sets]
        lo = min(v.min() for v in values)
        hi = max(v.max() for v in values)
        if all(np.all(v == np.round(v)) for v in values) and hi - lo <= 40:
            bins = np.arange(lo - 0.5, hi + 1.5)  # counts: one bin per integer
        else:
            bins = np.linspace(lo, hi if hi > lo else lo + 1, 31)
        for (label, _), v, color in zip(sets, values, COLORS):
            ax.hist(v, bins=bins, density=True, histtype="step", lw=1.4, color=color, label=label)
        ax.set_title(name, fontsize=9)
        ax.tick_params(labelsize=7)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle("Window-end feature distributions: D_h (human stand-in config) vs synthetic agents "
                 f"before and after `usar calibrate` ({STANDIN})", fontsize=11)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=70)
    plt.close(fig)


def calibration_statistics(report: dict, out: Path) -> None:
    """The mission-level statistics `usar calibrate` matched, from its report: target, start, fit."""
    stats = report["stats"]
    cols = 6
    rows = (len(stats) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(18, 3 * rows))
    labels = [("target", "D_h (target)"), ("before", "default agents (start)"), ("after", "calibrated (fit)")]
    for ax, s in zip(axes.flat, stats):
        values = [np.asarray(s[k], float) for k, _ in labels]
        lo, hi = min(v.min() for v in values), max(v.max() for v in values)
        bins = np.linspace(lo, hi if hi > lo else lo + 1, 16)
        for (_, label), v, color in zip(labels, values, COLORS):
            ax.hist(v, bins=bins, density=True, histtype="step", lw=1.4, color=color, label=label)
        ax.set_title(s["name"], fontsize=9)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(stats):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    b, a = report["before"]["distance"], report["after"]["distance"]
    fig.suptitle(f"`usar calibrate` statistics per mission ({report['target_missions']} target missions, "
                 f"{report['episodes']} per candidate): distance {b:.2f} before, {a:.2f} after ({STANDIN})",
                 fontsize=11)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=60)
    plt.close(fig)
