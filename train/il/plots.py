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
KIND = {"rl": "online RL", "rl-long": "online RL, longer", "bc": "imitation (BC)", "bc-long": "BC, longer",
        "bc-2k": "BC on 2000 episodes", "bc-2k-long": "BC on 2000 episodes, longer", "ft": "BC + online RL fine-tuning", "ft-long": "BC longer + online RL fine-tuning",
        "ft-long-slow": "the same fine-tuning at Adam 1e-6"}
COLOR = {"rl": "C0", "rl-long": "C9", "bc": "C3", "bc-long": "C1", "bc-2k": "C4", "bc-2k-long": "C6", "ft": "C2", "ft-long": "C8", "ft-long-slow": "C5", "expert": "0.5"}
# The kinds in the order of figure 5.5's bars and the table's columns.
KINDS = ["rl", "rl-long", "bc", "bc-long", "bc-2k", "bc-2k-long", "ft", "ft-long", "ft-long-slow"]


def band(ax, x, stats, ls, color, label):
    """One metric over a run's evaluations: its mean and its 95% interval."""
    ax.plot(x, [e["mean"] for e in stats], ls, marker="o", ms=3, color=color, label=label)
    ax.fill_between(x, [e["lo"] for e in stats], [e["hi"] for e in stats], color=color, alpha=0.15)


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
            for kind, ls in (("rl", "-"), ("rl-long", "--")):
                m = runs.get((kind, c))
                if not m:
                    continue
                band(ax, [e["steps"] for e in m["evals"]], [e[k] for e in m["evals"]], ls, f"C{j}", f"{NAMES[c]} ({KIND[kind]})")
        ax.set_title(k.replace("_", " "))
        ax.set_xscale("symlog", linthresh=10_000)
        ax.set_xlabel("joint environment steps (linear to 10k, then log)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Figure 5.4: online RL on the top-left region (10 eval episodes per point, 95% bootstrap interval)", fontsize=10)
    fig.tight_layout()
    fig.savefig(a.figures / "fig5.4-online-rl.png", dpi=90)
    plt.close(fig)
    # Figure 5.5: end-of-training performance per configuration and method.
    keys = ["reward", "m1", "rubble_cleared", "regular_stabilized", "critical_stabilized", "evacuated"]
    fig, axes = plt.subplots(1, len(keys), figsize=(19, 3.4))
    kinds = KINDS + ["expert"]
    width = 0.8 / len(kinds)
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
                xs.append(i + (j - (len(kinds) - 1) / 2) * width)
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
        for kind, ls in (("bc", ":"), ("bc-long", "-"), ("bc-2k", "-."), ("bc-2k-long", "-.")):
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
            band(axes[2], x, [e["m1"] for e in ev], ls, f"C{j}", lab)
    for ax, t in zip(axes, ("NLL (validation solid, training dashed)", "validation accuracy", "evaluation M1 (sampled)")):
        ax.set_title(t, fontsize=9)
        ax.set_xlabel("updates of 200 pairs")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=6)
    fig.suptitle("Behaviour cloning on the top-left region: fit against updates (5 held-out episodes; M1 over 10 episodes, 95% bootstrap)", fontsize=10)
    fig.tight_layout()
    fig.savefig(a.figures / "fig-bc-curves.png", dpi=90)
    plt.close(fig)
    # Fine-tuning against online RL from scratch at the same longer budget:
    # M1 and reward against joint steps.
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.3))
    for j, c in enumerate(CONFIGS):
        for kind, ls in (("ft-long", "-"), ("ft-long-slow", "-."), ("rl-long", "--")):
            m = runs.get((kind, c))
            if not m:
                continue
            for ax, k in zip(axes, ("m1", "reward")):
                band(ax, [e["steps"] for e in m["evals"]], [e[k] for e in m["evals"]], ls, f"C{j}", f"{NAMES[c]} ({KIND[kind]})")
        if runs.get(("ft-long", c)) and experts[c]:
            axes[0].axhline(experts[c]["m1"]["mean"], color=f"C{j}", ls=":", label=f"{NAMES[c]}: planning agents (experts)")
    for ax, k in zip(axes, ("M1", "reward")):
        ax.set_title(k, fontsize=9)
        ax.set_xlabel("joint environment steps")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Fine-tuning the continued BC policy by online RL (B.4), and online RL from scratch (10 eval episodes, 95% bootstrap)", fontsize=9)
    fig.tight_layout()
    fig.savefig(a.figures / "fig-finetune.png", dpi=90)
    plt.close(fig)
    for c in CONFIGS:
        row = {"config": c}
        for kind in KINDS:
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
    lines = ["| configuration | expert M1 (dataset) | " + " | ".join(f"{KIND[k]} M1" for k in KINDS) + " | BC val. accuracy (BC / longer / 2000 ep. / 2000 ep., longer) |",
             "|---|" + "---:|" * (len(KINDS) + 2)]
    fmt = lambda s: f"{s['mean']:.1f} [{s['lo']:.1f}, {s['hi']:.1f}]" if s else "–"  # noqa: E731
    for r in table:
        g = lambda k: r[k]["final"]["m1"] if k in r else None  # noqa: E731
        acc = [f"{r[k]['final']['val_acc']:.3f}" if k in r else "–" for k in ("bc", "bc-long", "bc-2k", "bc-2k-long")]
        lines.append(f"| {NAMES[r['config']]} | {fmt(r['expert']['m1'] if r['expert'] else None)} | "
                     + " | ".join(fmt(g(k)) for k in KINDS) + f" | {' / '.join(acc)} |")
    (a.results / "il-results.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
