"""How good a gate is on held-out candidates: the error of its prediction,
how well it orders candidates, and what its decisions would be worth.

Decision quality is the question the advisor asks: of the candidates the
model would deliver (predicted gain > 0) and those it would hold back, what
did delivering them measurably do to the final score? Each group's mean
measured gain gets a bootstrap 95% interval: 4000 resamples of the
validation candidates with replacement (seed 0), the 2.5th to 97.5th
percentile of the group's mean over them. The difference delivered − held
is taken on the same resamples. Candidates of one episode are not
independent, so these intervals are narrower than ones over episodes would
be; the report says so.
"""

from __future__ import annotations

import numpy as np

RESAMPLES = 4000
BOOTSTRAP_SEED = 0
CHUNK = 200  # resamples drawn at a time (memory; the draws are the same for any N)


def rmse(pred: np.ndarray, y: np.ndarray) -> float:
    return float(np.sqrt(np.mean((pred.astype(np.float64) - y) ** 2)))


def pearson(a: np.ndarray, b: np.ndarray) -> float | None:
    a, b = a.astype(np.float64), b.astype(np.float64)
    if len(a) < 2 or a.std() == 0 or b.std() == 0:
        return None
    return float(np.corrcoef(a, b)[0, 1])


def _ranks(a: np.ndarray) -> np.ndarray:
    """Ranks with ties given their mean rank."""
    order = np.argsort(a, kind="stable")
    ranks = np.empty(len(a), np.float64)
    ranks[order] = np.arange(len(a), dtype=np.float64)
    _, inv, counts = np.unique(a, return_inverse=True, return_counts=True)
    sums = np.bincount(inv, weights=ranks)
    return (sums / counts)[inv]


def spearman(a: np.ndarray, b: np.ndarray) -> float | None:
    return pearson(_ranks(a), _ranks(b)) if len(a) >= 2 else None


def noise_floor(gain_seeds: np.ndarray) -> float | None:
    """The RMSE a perfect predictor of the expected gain would still show
    against the measured mean of K seeds: sqrt(mean(var_k / K))."""
    k = gain_seeds.shape[1]
    if k < 2:
        return None
    var = gain_seeds.astype(np.float64).var(axis=1, ddof=1)
    return float(np.sqrt(np.mean(var / k)))


def bootstrap_groups(gain: np.ndarray, groups: dict[str, np.ndarray],
                     resamples: int = RESAMPLES, seed: int = BOOTSTRAP_SEED) -> dict[str, np.ndarray]:
    """Mean gain of each group (a boolean mask over candidates) in each
    resample, [resamples] per group; NaN where a resample drew none of it."""
    n = len(gain)
    rng = np.random.default_rng(seed)
    out = {name: np.empty(resamples) for name in groups}
    g = gain.astype(np.float64)
    done = 0
    while done < resamples:
        size = min(CHUNK, resamples - done)
        idx = rng.integers(0, n, size=(size, n))
        gi = g[idx]
        for name, mask in groups.items():
            m = mask[idx]
            count = m.sum(axis=1)
            with np.errstate(invalid="ignore", divide="ignore"):
                out[name][done : done + size] = np.where(count > 0, (gi * m).sum(axis=1) / count, np.nan)
        done += size
    return out


def _ci(samples: np.ndarray) -> list[float] | None:
    finite = samples[np.isfinite(samples)]
    if len(finite) == 0:
        return None
    lo, hi = np.percentile(finite, [2.5, 97.5])
    return [float(lo), float(hi)]


def decisions(pred: np.ndarray, gain: np.ndarray, threshold: float = 0.0,
              resamples: int = RESAMPLES, seed: int = BOOTSTRAP_SEED) -> dict:
    """Mean measured gain of every candidate, of those the model would deliver
    (pred > threshold) and of those it would hold back, with bootstrap CIs;
    and delivered − held on the same resamples."""
    deliver = pred > threshold
    groups = {"all": np.ones(len(gain), bool), "delivered": deliver, "held_back": ~deliver}
    boot = bootstrap_groups(gain, groups, resamples, seed) if len(gain) else {k: np.array([]) for k in groups}
    out: dict = {"threshold": threshold, "resamples": resamples, "bootstrap_seed": seed}
    for name, mask in groups.items():
        n = int(mask.sum())
        out[name] = {
            "candidates": n,
            "mean_gain": float(gain[mask].mean()) if n else None,
            "ci95": _ci(boot[name]),
        }
    diff = boot["delivered"] - boot["held_back"]
    both = out["delivered"]["candidates"] and out["held_back"]["candidates"]
    out["delivered_minus_held_back"] = {
        "mean_gain": out["delivered"]["mean_gain"] - out["held_back"]["mean_gain"] if both else None,
        "ci95": _ci(diff) if both else None,
    }
    # What the gate would add over delivering everything, per candidate
    # proposed: holding back a candidate forgoes its gain (positive or negative).
    out["gated_total_per_candidate"] = float((gain * deliver).mean()) if len(gain) else None
    out["ungated_total_per_candidate"] = float(gain.mean()) if len(gain) else None
    return out


def per_type(pred: np.ndarray, gain: np.ndarray, types: np.ndarray, names: list[str]) -> list[dict]:
    """Counts, mean measured and predicted gain and the share delivered, per type."""
    rows = []
    for i, name in enumerate(names):
        m = types == i
        n = int(m.sum())
        rows.append({
            "type": name,
            "candidates": n,
            "mean_gain": float(gain[m].mean()) if n else None,
            "mean_predicted": float(pred[m].mean()) if n else None,
            "delivered_share": float((pred[m] > 0).mean()) if n else None,
        })
    return rows


def metrics(pred: np.ndarray, gain: np.ndarray, gain_seeds: np.ndarray, baseline: float) -> dict:
    """Error and ordering: RMSE and MAE of the prediction, the RMSE of always
    predicting `baseline` (the training mean), the noise floor, and the
    Pearson and Spearman correlations of predicted and measured gain."""
    return {
        "candidates": int(len(gain)),
        "rmse": rmse(pred, gain),
        "mae": float(np.mean(np.abs(pred.astype(np.float64) - gain))),
        "rmse_constant_baseline": rmse(np.full_like(gain, baseline), gain),
        "rmse_noise_floor": noise_floor(gain_seeds),
        "pearson": pearson(pred, gain),
        "spearman": spearman(pred, gain),
    }


def _fmt(v, spec: str = ".2f") -> str:
    return "–" if v is None else format(v, spec)


def _ci_fmt(ci) -> str:
    return "–" if ci is None else f"[{ci[0]:+.2f}, {ci[1]:+.2f}]"


def markdown(result: dict) -> str:
    """The results table of a run (`results/gate.md`)."""
    v, d, t = result["validation"], result["decisions"], result["train_metrics"]
    data = result["data"]
    lines = [
        f"# Advisor gate: {result['architecture']}",
        "",
        f"Data: `{data['file']}`, {data['candidates']} candidates from {data['episodes']} episodes, "
        f"{data['continuation_seeds']} continuation seeds each. Split by episode: "
        f"{result['split']['train_episodes']} episodes ({result['split']['train_candidates']} candidates) "
        f"for training, {result['split']['val_episodes']} held out ({v['candidates']} candidates) for "
        f"validation (split seed {result['split']['seed']}). Training seed {result['seed']}, "
        f"{result['epochs']} epochs, {result['loss']} loss; the model after the last epoch is the one reported.",
        "",
        "| | validation | training |",
        "|---|---:|---:|",
        f"| RMSE (M1 points) | {_fmt(v['rmse'])} | {_fmt(t['rmse'])} |",
        f"| MAE | {_fmt(v['mae'])} | {_fmt(t['mae'])} |",
        f"| RMSE of the training mean | {_fmt(v['rmse_constant_baseline'])} | {_fmt(t['rmse_constant_baseline'])} |",
        f"| RMSE noise floor (seed spread / √K) | {_fmt(v['rmse_noise_floor'])} | {_fmt(t['rmse_noise_floor'])} |",
        f"| Pearson r (predicted, measured) | {_fmt(v['pearson'], '.3f')} | {_fmt(t['pearson'], '.3f')} |",
        f"| Spearman ρ | {_fmt(v['spearman'], '.3f')} | {_fmt(t['spearman'], '.3f')} |",
        "",
        f"Decisions on the validation candidates (deliver when the predicted gain > {d['threshold']:g}); "
        f"mean measured gain in M1 points, bootstrap 95% CI over candidates "
        f"({d['resamples']} resamples, seed {d['bootstrap_seed']}; candidates of one episode are not "
        "independent, so intervals over episodes would be wider):",
        "",
        "| group | candidates | mean measured gain | 95% CI |",
        "|---|---:|---:|---:|",
    ]
    for name, label in (("all", "all (rules only)"), ("delivered", "delivered by the gate"),
                        ("held_back", "held back by the gate")):
        g = d[name]
        lines.append(f"| {label} | {g['candidates']} | {_fmt(g['mean_gain'], '+.2f')} | {_ci_fmt(g['ci95'])} |")
    dm = d["delivered_minus_held_back"]
    lines.append(f"| delivered − held back | | {_fmt(dm['mean_gain'], '+.2f')} | {_ci_fmt(dm['ci95'])} |")
    lines += [
        "",
        f"Total measured gain per proposed candidate: {_fmt(d['ungated_total_per_candidate'], '+.3f')} "
        f"delivering every one, {_fmt(d['gated_total_per_candidate'], '+.3f')} delivering what the gate passes.",
        "",
        "| type | validation candidates | mean measured gain | mean predicted | share delivered |",
        "|---|---:|---:|---:|---:|",
    ]
    for r in result["per_type"]:
        lines.append(f"| {r['type']} | {r['candidates']} | {_fmt(r['mean_gain'], '+.2f')} "
                     f"| {_fmt(r['mean_predicted'], '+.2f')} | {_fmt(r['delivered_share'], '.2f')} |")
    return "\n".join(lines) + "\n"
