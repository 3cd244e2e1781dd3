"""Figures 5.4 and 5.5 from the IL/RL runs, and the results table.

    python -m il.plots --runs il/runs --data DIR --results il/results --figures il/figures
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .common import CONFIGS, METRICS, bootstrap_ci  # noqa: E402

NAMES = {"fixed-hard": "fixed, hard", "fixed-soft": "fixed, soft", "victims": "victims randomized", "all": "all randomized"}
KIND = {"rl": "online RL", "bc": "imitation (BC)", "bc-long": "BC, longer", "ft": "BC + online RL fine-tuning"}
COLOR = {"rl": "C0", "bc": "C3", "bc-long": "C1", "ft": "C2", "expert": "0.5"}


def load(runs: Path) -> dict:
    out = {}
    for f in sorted(runs.glob("*/metrics.json")):
        m = json.loads(f.read_text())
        out[(m["kind"], m["config_name"])] = m
    return out


def expert(data: Path, name: str) -> dict | None:
    f = data / f"{name}.npz"
    if not f.exists():
        return None
    z = np.load(f)
    return {k: bootstrap_ci(z[f"expert_{k}"], seed=0) for k in METRICS} | {"episodes": int(len(z["seeds"]))}


def main(argv=None) -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--runs", type=Path, default=Path("il/runs"))
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--results", type=Path, default=Path("il/results"))
    p.add_argument("--figures", type=Path, default=Path("il/figures"))
    a = p.parse_args(argv)
    a.results.mkdir(parents=True, exist_ok=True)
    a.figures.mkdir(parents=True, exist_ok=True)
    runs = load(a.runs)
    experts = {c: expert(a.data, c) for c in CONFIGS}
    # Figure 5.4: online RL's curves, per configuration.
    keys = ["reward", "rubble_cleared", "regular_stabilized", "critical_stabilized"]
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.3))
    for ax, k in zip(axes, keys):
        for j, c in enumerate(CONFIGS):
            m = runs.get(("rl", c))
            if not m:
                continue
            x = [e["steps"] for e in m["evals"]]
            ax.plot(x, [e[k]["mean"] for e in m["evals"]], marker="o", ms=3, color=f"C{j}", label=NAMES[c])
            ax.fill_between(x, [e[k]["lo"] for e in m["evals"]], [e[k]["hi"] for e in m["evals"]], color=f"C{j}", alpha=0.15)
        ax.set_title(k.replace("_", " "))
        ax.set_xlabel("joint environment steps")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Figure 5.4: online RL on the top-left region (10 eval episodes per point, 95% bootstrap interval)", fontsize=10)
    fig.tight_layout()
    fig.savefig(a.figures / "fig5.4-online-rl.png", dpi=90)
    plt.close(fig)
    # Figure 5.5: end-of-training performance per configuration and method.
    keys = ["reward", "m1", "rubble_cleared", "regular_stabilized", "critical_stabilized", "evacuated"]
    fig, axes = plt.subplots(1, len(keys), figsize=(19, 3.4))
    kinds = ["rl", "bc", "bc-long", "ft", "expert"]
    width = 0.16
    table = []
    for ax, k in zip(axes, keys):
        for j, kind in enumerate(kinds):
            xs, ys, err = [], [], [[], []]
            for i, c in enumerate(CONFIGS):
                if kind == "expert":
                    s = experts[c][k] if experts[c] else None
                else:
                    m = runs.get((kind, c))
                    s = m["evals"][-1][k] if m else None
                if s is None:
                    continue
                xs.append(i + (j - 2) * width)
                ys.append(s["mean"])
                err[0].append(s["mean"] - s["lo"])
                err[1].append(s["hi"] - s["mean"])
            if not xs:  # a kind with no runs gets no legend entry
                continue
            ax.bar(xs, ys, width, yerr=err, color=COLOR[kind], label=KIND.get(kind, "planning agents (experts)"), capsize=2)
        ax.set_xticks(range(len(CONFIGS)))
        ax.set_xticklabels([NAMES[c] for c in CONFIGS], rotation=30, fontsize=7)
        ax.set_title(k.replace("_", " "))
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=7)
    n_exp = max((e["episodes"] for e in experts.values() if e), default=0)
    fig.suptitle(f"Figure 5.5: end of training, per configuration (10 eval episodes; experts: their {n_exp} dataset episodes)", fontsize=10)
    fig.tight_layout()
    fig.savefig(a.figures / "fig5.5-rl-vs-il.png", dpi=90)
    plt.close(fig)
    # Behaviour cloning's curves: training and validation NLL, validation
    # accuracy and evaluation M1 against updates (BC and its continuation).
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.3))
    for j, c in enumerate(CONFIGS):
        for kind, ls in (("bc", ":"), ("bc-long", "-")):
            m = runs.get((kind, c))
            if not m:
                continue
            ev = m["evals"]
            x = [e["updates"] for e in ev]
            lab = f"{NAMES[c]} ({KIND[kind]})"
            axes[0].plot(x, [e["val_nll"] for e in ev], ls, marker="o", ms=3, color=f"C{j}", label=lab)
            tr = [(e["updates"], e["train_nll"]) for e in ev if "train_nll" in e and e["train_nll"] == e["train_nll"]]
            if tr:
                axes[0].plot(*zip(*tr), "--", color=f"C{j}", alpha=0.6, label=f"{NAMES[c]} training NLL")
            axes[1].plot(x, [e["val_acc"] for e in ev], ls, marker="o", ms=3, color=f"C{j}", label=lab)
            axes[2].plot(x, [e["m1"]["mean"] for e in ev], ls, marker="o", ms=3, color=f"C{j}", label=lab)
            axes[2].fill_between(x, [e["m1"]["lo"] for e in ev], [e["m1"]["hi"] for e in ev], color=f"C{j}", alpha=0.15)
    for ax, t in zip(axes, ("NLL (validation solid, training dashed)", "validation accuracy", "evaluation M1 (sampled)")):
        ax.set_title(t, fontsize=9)
        ax.set_xlabel("updates of 200 pairs")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=6)
    fig.suptitle("Behaviour cloning on the top-left region: fit against updates (5 held-out episodes; M1 over 10 episodes, 95% bootstrap)", fontsize=10)
    fig.tight_layout()
    fig.savefig(a.figures / "fig-bc-curves.png", dpi=90)
    plt.close(fig)
    for c in CONFIGS:
        row = {"config": c}
        for kind in ("rl", "bc", "bc-long", "ft"):
            m = runs.get((kind, c))
            if m:
                row[kind] = {"seed": m["seed"], "eval_seed": m["eval_seed"], "wall_s": m["wall_s"],
                             "budget": m.get("steps", m.get("samples")), "budget_unit": "samples" if kind.startswith("bc") else "joint steps",
                             "updates": m.get("updates", m.get("batches")), "final": m["evals"][-1],
                             "data_seed": m.get("data_seed"), "greedy": m.get("greedy"), "init": m.get("init"),
                             "prior": m.get("prior"), "run_updates": m.get("run_updates")}
        row["expert"] = experts[c]
        table.append(row)
    (a.results / "il-results.json").write_text(json.dumps(table, indent=1))
    lines = ["| configuration | expert M1 (dataset) | online RL M1 | BC M1 | BC longer M1 | BC longer M1, greedy | BC + RL M1 | BC val. accuracy |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    fmt = lambda s: f"{s['mean']:.1f} [{s['lo']:.1f}, {s['hi']:.1f}]" if s else "–"  # noqa: E731
    for r in table:
        g = lambda k: r[k]["final"]["m1"] if k in r else None  # noqa: E731
        acc = [f"{r[k]['final']['val_acc']:.3f}" for k in ("bc", "bc-long") if k in r]
        lines.append(f"| {NAMES[r['config']]} | {fmt(r['expert']['m1'] if r['expert'] else None)} | {fmt(g('rl'))} | {fmt(g('bc'))} | "
                     f"{fmt(g('bc-long'))} | {fmt(r['bc-long']['greedy']['m1'] if r.get('bc-long', {}).get('greedy') else None)} | {fmt(g('ft'))} | {' / '.join(acc) or '–'} |")
    (a.results / "il-results.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
