"""How close the synthetic feature distributions are to the target (D_h), before
and after `usar calibrate`: per-feature Wasserstein-1 and Kolmogorov–Smirnov
distances over window-end rows, and the overlaid histograms.

    python -m forecast.calibration --target data/forecast/dh.npz \
        --before data/forecast/default.npz --after data/forecast/df.npz \
        --json train/forecast/results/calibration.json \
        --png train/forecast/figures/calibration.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy import stats

from . import data, plots


def distances(target: data.Missions, other: data.Missions) -> dict:
    """Per feature: W1 in the feature's units, W1 over the target's std, and the KS statistic."""
    out = {}
    a_rows, b_rows = target.rows(), other.rows()
    columns = [(n, a_rows[:, i], b_rows[:, i]) for i, n in enumerate(data.FEATURE_NAMES)]
    columns.append(("m1", target.m1.reshape(-1), other.m1.reshape(-1)))
    columns.append(("m1_final", target.m1_final, other.m1_final))
    for name, a, b in columns:
        w = stats.wasserstein_distance(a, b)
        sd = a.std()
        out[name] = {
            "wasserstein": float(w),
            "wasserstein_over_std": float(w / sd) if sd > 0 else None,
            "ks": float(stats.ks_2samp(a, b).statistic),
        }
    return out


def mean_of(d: dict, key: str) -> float:
    vals = [v[key] for k, v in d.items() if k in data.FEATURE_NAMES and v[key] is not None]
    return float(np.mean(vals))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--target", required=True)
    p.add_argument("--before", required=True, help="default agent params")
    p.add_argument("--after", required=True, help="calibrated agent params")
    p.add_argument("--holdout", help="another set of the target config (D_vh), for reference")
    p.add_argument("--report", type=Path, help="usar calibrate's report JSON, for its statistics' histograms")
    p.add_argument("--report-png", type=Path)
    p.add_argument("--json", type=Path, required=True)
    p.add_argument("--png", type=Path, required=True)
    a = p.parse_args()
    target = data.load(a.target, "D_h")
    before = data.load(a.before, "default agents")
    after = data.load(a.after, "D_f (calibrated)")
    sets = [("D_h", target), ("default agents (before)", before), ("D_f calibrated (after)", after)]
    report = {"target": {"file": a.target, "missions": len(target)},
              "before": {"file": a.before, "missions": len(before), "distances": distances(target, before)},
              "after": {"file": a.after, "missions": len(after), "distances": distances(target, after)}}
    if a.holdout:
        hold = data.load(a.holdout, "D_vh")
        report["holdout"] = {"file": a.holdout, "missions": len(hold), "distances": distances(target, hold)}
        sets.append(("D_vh (same config as D_h)", hold))
    named = {"target": target, "before": before, "after": after}
    if a.holdout:
        named["holdout"] = hold
    for k, s in named.items():
        report[k]["m1_final_mean"] = float(s.m1_final.mean())
        report[k]["m1_final_std"] = float(s.m1_final.std())
        report[k]["seeds"] = [min(s.seeds()), max(s.seeds())] if s.seeds() else None
    for k in ("before", "after", "holdout"):
        if k in report:
            d = report[k]["distances"]
            report[k]["mean_over_features"] = {"wasserstein_over_std": mean_of(d, "wasserstein_over_std"),
                                               "ks": mean_of(d, "ks")}
    a.json.parent.mkdir(parents=True, exist_ok=True)
    a.json.write_text(json.dumps(report, indent=1) + "\n")
    plots.calibration(sets, a.png)
    if a.report:
        cal = json.loads(a.report.read_text())
        report["usar_calibrate"] = {"distance_before": cal["before"]["distance"],
                                    "distance_after": cal["after"]["distance"],
                                    "m1_before": cal["before"]["m1_mean"], "m1_after": cal["after"]["m1_mean"],
                                    "evaluations": len(cal["evaluations"]), "seconds": cal["seconds"]}
        a.json.write_text(json.dumps(report, indent=1) + "\n")
        plots.calibration_statistics(cal, a.report_png)
    print(json.dumps({k: report[k].get("mean_over_features") for k in ("before", "after", "holdout") if k in report}))


if __name__ == "__main__":
    main()
