"""The experiment designs of section 5.3.2, each a group of training runs started
together (one process and one torch thread per run, all on the same CPU for
the same budget), then the figures and a results table.

    python -m forecast.experiments design1 --data data/forecast --budget 480 --seed 1
    python -m forecast.experiments design2 --data data/forecast --budget 480 --seed 1   # needs dvi.npz

design1: train on D_h or on D_f, validate on D_vh: transformer long and short
(figures 5.6, 5.7) and the step-wise MLP for long (figure 5.10).
design2: train on D_vh or on D_vh ∪ D_f, validate on D_vi (figures 5.8, 5.9).
Each design ends with bootstrap intervals of every run's validation RMSE and
of the paired differences its figures compare (`forecast.evaluate`).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from . import data as datasets
from . import evaluate, plots

HERE = Path(__file__).resolve().parent
STANDIN = "stand-in: planning agents, no human data yet"
SETS = {
    "dh": f"D_h (12 missions, human-stand-in config; {STANDIN})",
    "dvh": f"D_vh (32 missions, human-stand-in config, other seeds; {STANDIN})",
    "df": "D_f (3000 missions, calibrated agents)",
    "dvi": "D_vi (184 advised missions)",
}


def run_group(runs: list[dict], data: Path, out: Path, budget: float, seed: int) -> list[dict]:
    """Starts every run at once and waits for all; returns their metrics."""
    procs = []
    for r in runs:
        cmd = [sys.executable, "-m", "forecast.train", "--arch", r["arch"], "--kind", r["kind"],
               "--train", *[str(data / f"{t}.npz") for t in r["train"]], "--val", str(data / f"{r['val']}.npz"),
               "--budget", str(budget), "--seed", str(seed), "--out", str(out / r["id"])]
        log = open(out / f"{r['id']}.log", "w")
        procs.append((r, subprocess.Popen(cmd, cwd=HERE.parent, stdout=log, stderr=subprocess.STDOUT), log))
    failed = []
    for r, p, log in procs:
        if p.wait() != 0:
            failed.append(r["id"])
        log.close()
    if failed:
        raise SystemExit(f"runs failed: {failed} (logs in {out})")
    return [json.loads((out / r["id"] / "metrics.json").read_text()) for r in runs]


def row(r: dict, m: dict) -> dict:
    f = m["final"]
    return {"id": r["id"], "figure": r["figure"], "arch": m["arch"], "kind": m["kind"],
            "train": "+".join(r["train"]), "val": r["val"], "train_missions": m["train"]["missions"],
            "val_missions": m["val"]["missions"], "parameters": m["parameters"], "seed": m["seed"],
            "budget_s": m["budget_s"], "steps": m["steps"], "epochs": m["epochs"],
            "val_rmse_all": round(f["val_rmse_all"], 2), "val_rmse_final": round(f["val_rmse_final"], 2),
            "train_rmse_all": round(f["train_rmse_all"], 2), "train_rmse_final": round(f["train_rmse_final"], 2),
            "best_val_rmse_all": round(min(p["val_rmse_all"] for p in m["curve"]), 2),
            "best_val_rmse_final": round(min(p["val_rmse_final"] for p in m["curve"]), 2)}


def markdown(rows: list[dict], note: str) -> str:
    lines = [note, "",
             "| figure | model | task | trained on | validated on | seed | budget | steps (epochs) "
             "| val RMSE, all windows | val RMSE, final window | best val RMSE all / final during the run |",
             "|---|---|---|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['figure']} | {r['arch']} | {r['kind']} | {r['train']} ({r['train_missions']}) "
                     f"| {r['val']} ({r['val_missions']}) | {r['seed']} | {r['budget_s']:.0f} s | {r['steps']} "
                     f"({r['epochs']:.0f}) | {r['val_rmse_all']:.1f} | {r['val_rmse_final']:.1f} "
                     f"| {r['best_val_rmse_all']:.1f} / {r['best_val_rmse_final']:.1f} |")
    return "\n".join(lines) + "\n"


def design(name: str, runs: list[dict], figures: list, pairs: list[tuple[str, str]], args) -> None:
    data, root = Path(args.data), Path(args.runs)
    out = root / name
    out.mkdir(parents=True, exist_ok=True)
    for r in runs:
        for t in r["train"] + [r["val"]]:
            if not (data / f"{t}.npz").exists():
                raise SystemExit(f"{name}: {data / (t + '.npz')} does not exist yet ({SETS[t]}); "
                                 "nothing was run")
    results = Path(args.results)
    results.mkdir(parents=True, exist_ok=True)
    # Every run of a design is validated on the same set, so differences are paired.
    (val,) = {r["val"] for r in runs}
    if not args.evaluate_only:
        started = time.time()
        metrics = run_group(runs, data, out, args.budget, args.seed)
        report(name, runs, figures, metrics, out, results, args, time.time() - started)
    ci = evaluate.evaluate(out, datasets.load(data / f"{val}.npz"), [r["id"] for r in runs], pairs)
    (results / f"{name}-ci.json").write_text(json.dumps(ci, indent=1) + "\n")
    (results / f"{name}-ci.md").write_text(evaluate.markdown(ci))
    print(evaluate.markdown(ci))


def report(name, runs, figures, metrics, out: Path, results: Path, args, wall_s: float) -> None:
    """The figures and the results table of a design's runs."""
    by_id = {r["id"]: out / r["id"] for r in runs}
    fig_dir = Path(args.figures)
    for fname, title, ids in figures:
        plots.curves([(label, by_id[i]) for label, i in ids], title, fig_dir / fname)
    rows = [row(r, m) for r, m in zip(runs, metrics)]
    note = (f"{name}: {len(runs)} runs trained concurrently, one torch thread each, {args.budget:.0f} s "
            f"of training each, seed {args.seed}. Data sets: " + "; ".join(
                f"{k} = {v}" for k, v in SETS.items() if any(k in r["train"] + [r["val"]] for r in runs)) + ".")
    (results / f"{name}.json").write_text(json.dumps(
        {"note": note, "wall_s": round(wall_s, 1), "rows": rows}, indent=1) + "\n")
    (results / f"{name}.md").write_text(markdown(rows, note))
    print(markdown(rows, note))


def design1(args) -> None:
    runs = []
    for arch, kind, fig in [("transformer", "long", "5.6/5.10"), ("transformer", "short", "5.7"),
                            ("mlp", "long", "5.10")]:
        for t in ("dh", "df"):
            runs.append({"id": f"{kind}-{arch}-{t}", "arch": arch, "kind": kind, "train": [t], "val": "dvh",
                         "figure": fig})
    figures = [
        ("fig5.6-long-dh-vs-df.png", "Long-term (final M1), transformer: D_h | D_f -> D_vh",
         [("D_h", "long-transformer-dh"), ("D_f", "long-transformer-df")]),
        ("fig5.7-short-dh-vs-df.png", "Short-term (M1 in 60 s), transformer: D_h | D_f -> D_vh",
         [("D_h", "short-transformer-dh"), ("D_f", "short-transformer-df")]),
        ("fig5.10-long-mlp-vs-transformer.png", "Long-term: transformer vs step-wise MLP, -> D_vh",
         [("transformer D_h", "long-transformer-dh"), ("MLP D_h", "long-mlp-dh"),
          ("transformer D_f", "long-transformer-df"), ("MLP D_f", "long-mlp-df")]),
    ]
    pairs = [("long-transformer-dh", "long-transformer-df"), ("short-transformer-dh", "short-transformer-df"),
             ("long-transformer-dh", "long-mlp-dh"), ("long-transformer-df", "long-mlp-df")]
    design("design1", runs, figures, pairs, args)


def design2(args) -> None:
    runs = []
    for kind in ("long", "short"):
        for t in (["dvh"], ["dvh", "df"]):
            runs.append({"id": f"{kind}-transformer-{'-'.join(t)}", "arch": "transformer", "kind": kind,
                         "train": t, "val": "dvi", "figure": "5.8" if kind == "long" else "5.9"})
    figures = [
        ("fig5.8-long-dvh-vs-dvh-df.png", "Long-term, transformer: D_vh | D_vh+D_f -> D_vi",
         [("D_vh", "long-transformer-dvh"), ("D_vh+D_f", "long-transformer-dvh-df")]),
        ("fig5.9-short-dvh-vs-dvh-df.png", "Short-term, transformer: D_vh | D_vh+D_f -> D_vi",
         [("D_vh", "short-transformer-dvh"), ("D_vh+D_f", "short-transformer-dvh-df")]),
    ]
    pairs = [("long-transformer-dvh", "long-transformer-dvh-df"), ("short-transformer-dvh", "short-transformer-dvh-df")]
    design("design2", runs, figures, pairs, args)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("design", choices=["design1", "design2"])
    p.add_argument("--data", default="../data/forecast", help="directory of dh/dvh/df/dvi .npz")
    p.add_argument("--runs", default="forecast/runs")
    p.add_argument("--figures", default="forecast/figures")
    p.add_argument("--results", default="forecast/results")
    p.add_argument("--budget", type=float, default=480.0, help="seconds of training per run")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--evaluate-only", action="store_true",
                   help="only the confidence intervals of runs already trained")
    a = p.parse_args()
    {"design1": design1, "design2": design2}[a.design](a)


if __name__ == "__main__":
    main()
