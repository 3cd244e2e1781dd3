"""Figures 4.3 and 4.5-4.8 from the runs' metrics.json files, and the
summary table of every run (seeds, budgets, final M1 with its interval).

    python -m marl.plots --runs marl/runs --results marl/results --figures marl/figures
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

LABELS = {
    "gat": "GAT + max-pool comm + mask index (thesis)",
    "commnet": "CommNet (one-hot index)",
    "g2anet": "G2ANet (one-hot index)",
    "gat-nocomm": "GAT, no communication",
    "gat-onehot": "GAT + comm, one-hot index",
    "qmix": "QMix (BenchMARL)",
    "vdn": "VDN (BenchMARL)",
}
COLORS = {"gat": "C3", "commnet": "C0", "g2anet": "C2", "gat-nocomm": "C1", "gat-onehot": "C4", "qmix": "C5", "vdn": "C7"}
REGIONS = ("left", "middle", "right")
M1_MAX = {"left": 320, "middle": 210, "right": 420, "full": 950}
FEATURES = ["stab A", "stab B", "stab C", "unstab A", "unstab B", "unstab C", "rubble", "zone A", "zone B", "zone C",
            "medics", "engineers", "transporters", "I am here"]


def load(runs: Path) -> dict:
    out = {}
    for f in sorted(runs.glob("*/metrics.json")):
        m = json.loads(f.read_text())
        out[(m["region"], m["method"])] = m
    return out


def curve(ax, m, key="m1", label=None):
    x = [e["steps"] for e in m["evals"]]
    y = [e[key]["mean"] for e in m["evals"]]
    lo = [e[key]["lo"] for e in m["evals"]]
    hi = [e[key]["hi"] for e in m["evals"]]
    c = COLORS.get(m["method"])
    ax.plot(x, y, label=label or LABELS.get(m["method"], m["method"]), color=c, marker="o", ms=3)
    ax.fill_between(x, lo, hi, color=c, alpha=0.15)


def greedy(baselines, region):
    for b in baselines:
        if b["region"] == region and b["policy"] in ("greedy", "random"):
            yield b["policy"], b["m1_mean"]


def panel(runs, methods, regions, path, title, baselines, key="m1"):
    fig, axes = plt.subplots(1, len(regions), figsize=(4.2 * len(regions), 3.4), squeeze=False)
    for ax, r in zip(axes[0], regions):
        for meth in methods:
            if (r, meth) in runs:
                curve(ax, runs[(r, meth)], key)
        if key == "m1":
            for pol, v in greedy(baselines, r):
                ax.axhline(v, ls="--" if pol == "greedy" else ":", color="k", lw=0.8, label=f"{pol} team (usar graph baselines)")
            ax.set_ylim(0, M1_MAX[r] * 1.05)
        ax.set_title(f"{r} (M1 max {M1_MAX[r]})")
        ax.set_xlabel("joint environment steps")
        ax.set_ylabel("M1" if key == "m1" else key.replace("_", " "))
        ax.grid(alpha=0.3)
    axes[0][-1].legend(fontsize=6.5, loc="upper left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None) -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--runs", type=Path, default=Path("marl/runs"))
    p.add_argument("--results", type=Path, default=Path("marl/results"))
    p.add_argument("--figures", type=Path, default=Path("marl/figures"))
    a = p.parse_args(argv)
    a.figures.mkdir(parents=True, exist_ok=True)
    runs = load(a.runs)
    bpath = a.results / "baselines.json"
    baselines = json.loads(bpath.read_text()) if bpath.exists() else []
    note = "10 eval episodes per point, 95% bootstrap interval (20 resamples)"
    panel(runs, ["gat", "commnet", "g2anet", "qmix", "vdn"], REGIONS, a.figures / "fig4.3-methods.png",
          f"Figure 4.3: M1 per method ({note})", baselines)
    panel(runs, ["gat", "gat-nocomm"], REGIONS, a.figures / "fig4.6-communication.png",
          "Figure 4.6: communication ablation", baselines)
    panel(runs, ["gat", "gat-onehot"], REGIONS, a.figures / "fig4.7-indexing.png",
          "Figure 4.7: agent indexing, action mask vs one-hot id", baselines)
    if ("full", "gat") in runs:
        panel(runs, ["gat", "commnet"], ["full"], a.figures / "full-building.png", "Full building (79 nodes)", baselines)
    # Figure 4.5: the preconditions on the middle region.
    keys = ["rubble_cleared", "regular_stabilized", "critical_stabilized", "evacuated"]
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.3))
    for ax, k in zip(axes, keys):
        for meth in ["gat", "commnet", "g2anet", "qmix", "vdn"]:
            if ("middle", meth) in runs:
                curve(ax, runs[("middle", meth)], k)
        ax.set_title(k.replace("_", " "))
        ax.set_xlabel("joint environment steps")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=6.5)
    fig.suptitle("Figure 4.5: preconditions on the middle region (per episode)", fontsize=10)
    fig.tight_layout()
    fig.savefig(a.figures / "fig4.5-preconditions-middle.png", dpi=90)
    plt.close(fig)
    # Figure 4.8: attention weights by feature, first GAT layer, each normalized.
    have = [r for r in ("right", "left", "middle") if (r, "gat") in runs]
    if have:
        fig, axes = plt.subplots(len(have), 2, figsize=(10, 2.4 * len(have)), squeeze=False)
        for row, r in zip(axes, have):
            att = runs[(r, "gat")]["attention"]
            for ax, key, name in zip(row, ("w_p", "w_q"), ("w_P (the attending node)", "w_Q (its neighbour)")):
                w = np.array(att[key])
                w = w / (np.abs(w).max() + 1e-12)
                ax.bar(range(len(w)), w, color=["C3" if v > 0 else "C0" for v in w])
                ax.set_xticks(range(len(w)))
                ax.set_xticklabels(FEATURES, rotation=60, fontsize=7)
                ax.set_title(f"{r}: {name}", fontsize=9)
                ax.axhline(0, color="k", lw=0.5)
        fig.suptitle(f"Figure 4.8: GAT layer-1 attention weights by feature, eq. 4.16 (after {runs[(have[0], 'gat')]['steps']} steps)", fontsize=10)
        fig.tight_layout()
        fig.savefig(a.figures / "fig4.8-attention.png", dpi=90)
        plt.close(fig)
    # The summary of every run.
    rows = []
    for (r, meth), m in sorted(runs.items()):
        last, first = m["evals"][-1], m["evals"][0]
        best = max(m["evals"], key=lambda e: e["m1"]["mean"])
        rows.append({"region": r, "method": meth, "seed": m["seed"], "eval_seed": m.get("eval_seed"), "steps": m["steps"],
                     "wall_s": m["wall_s"] - m.get("paused_s", 0), "paused_s": m.get("paused_s", 0), "m1_first": first["m1"], "m1_last": last["m1"], "m1_best": best["m1"],
                     "best_at": best["steps"], "curve": [(e["steps"], round(e["m1"]["mean"], 1)) for e in m["evals"]]})
    (a.results / "marl-runs.json").write_text(json.dumps(rows, indent=1))
    lines = ["| region | method | steps | wall s | M1 at 0 | M1 at end [95% CI] | seed |", "|---|---|---:|---:|---:|---:|---|"]
    for x in rows:
        l = x["m1_last"]
        lines.append(f"| {x['region']} | {x['method']} | {x['steps']} | {x['wall_s']:.0f} | {x['m1_first']['mean']:.0f} | "
                     f"{l['mean']:.0f} [{l['lo']:.0f}, {l['hi']:.0f}] | {x['seed']} |")
    # Every method at the same budget: the largest step count every run of
    # the region reached (runs have evaluation points every EVAL_EVERY steps).
    meths = [m for m in LABELS if any((r, m) in runs for r in REGIONS)]
    lines.append("")
    lines.append("M1 at the budget every method reached, per region (mean [95% CI], 10 episodes):")
    lines.append("")
    lines.append("| region | steps | " + " | ".join(meths) + " | greedy | random |")
    lines.append("|---|---:|" + "---:|" * (len(meths) + 2))
    compare = []
    for r in REGIONS:
        have = [runs[(r, m)] for m in meths if (r, m) in runs]
        if not have:
            continue
        common = min(m["evals"][-1]["steps"] for m in have)
        row = {"region": r, "steps": common}
        cells = []
        for m in meths:
            e = next((e for e in runs[(r, m)]["evals"] if e["steps"] == common), None) if (r, m) in runs else None
            row[m] = e["m1"] if e else None
            cells.append(f"{e['m1']['mean']:.0f} [{e['m1']['lo']:.0f}, {e['m1']['hi']:.0f}]" if e else "–")
        base = {pol: v for pol, v in greedy(baselines, r)}
        row.update({k: base.get(k) for k in ("greedy", "random")})
        compare.append(row)
        lines.append(f"| {r} | {common} | " + " | ".join(cells) + f" | {base.get('greedy', '–')} | {base.get('random', '–')} |")
    (a.results / "marl-compare.json").write_text(json.dumps(compare, indent=1))
    (a.results / "marl-runs.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
