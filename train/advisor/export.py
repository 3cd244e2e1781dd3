"""Exports a trained gate to ONNX with its model card and golden vectors.

    python -m advisor.export --run advisor/runs/gate --data data/advisor/gate.npz \
        --name advisor-gate --out static/models

Writes NAME.onnx (input `x` [batch, 30] f32, output `gain` [batch], opset
17), NAME.json (the card the runtime `usar_forecast::GateModel` checks:
kind "gate", features_version and the 30 input names from the data's
manifest, training data summary, metrics, parameter count) and
NAME.golden.json (validation candidates, flat row-major `input` [n × 30],
and onnxruntime's `output` [n] for them). Before writing, onnxruntime must
agree with PyTorch to 1e-5 of the output's scale on every validation
candidate.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import torch

from . import data
from .model import GateMLP, parameter_count

OPSET = 17
TOLERANCE = 1e-5
GOLDEN_VECTORS = 48
CARD_VERSION = 1


def close(a: np.ndarray, b: np.ndarray) -> float:
    """Worst error relative to the output's scale, max |b| (at least 1 point):
    the rule of `usar_forecast::golden_error`."""
    if len(b) == 0:
        return 0.0
    return float(np.abs(a - b).max() / max(1.0, float(np.abs(b).max())))


def golden_rows(c: data.Candidates, val: np.ndarray, n: int = GOLDEN_VECTORS) -> np.ndarray:
    """Validation candidates for the golden file: the first of every (type,
    role) pair the validation split has, then evenly spaced others, up to n."""
    types, roles = c.types()[val], c.roles()[val]
    picked: list[int] = []
    for t in range(data.N_TYPES):
        for r in range(data.N_ROLES):
            hit = np.flatnonzero((types == t) & (roles == r))
            if len(hit) and len(picked) < n:
                picked.append(int(val[hit[0]]))
    for i in np.linspace(0, len(val) - 1, num=min(n, len(val))).astype(int):
        if len(picked) >= n:
            break
        if int(val[i]) not in picked:
            picked.append(int(val[i]))
    return np.array(sorted(picked), dtype=np.int64)


def export(run: Path, data_path: Path, name: str, out: Path, version: int = CARD_VERSION) -> dict:
    metrics = json.loads((run / "metrics.json").read_text())
    model = GateMLP(metrics["hidden"])
    model.load_state_dict(torch.load(run / "model.pt", weights_only=True))
    model.eval()
    c = data.load(data_path)
    if c.input_names != metrics["input_names"]:
        raise SystemExit(f"{data_path}: input names differ from the run's training data")
    split = metrics["split"]
    _, val = data.split_by_episode(c, split["val_fraction"], split["seed"])
    if len(val) != split["val_candidates"]:
        raise SystemExit(f"{data_path}: {len(val)} validation candidates, the run had {split['val_candidates']}")

    out.mkdir(parents=True, exist_ok=True)
    onnx_path = out / f"{name}.onnx"
    torch.onnx.export(
        model,
        (torch.zeros(1, data.GATE_INPUTS),),
        str(onnx_path),
        input_names=["x"],
        output_names=["gain"],
        dynamic_axes={"x": {0: "batch"}, "gain": {0: "batch"}},
        opset_version=OPSET,
        do_constant_folding=True,
        dynamo=False,
    )
    onnx.checker.check_model(onnx.load(str(onnx_path)))

    session = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    xv = c.x[val]
    with torch.no_grad():
        ref = model(torch.from_numpy(xv)).numpy()
    got = session.run(["gain"], {"x": xv})[0]
    if got.shape != (len(xv),):
        raise SystemExit(f"{name}: onnxruntime's output is {got.shape}, expected ({len(xv)},)")
    worst = close(got, ref)
    # One candidate at a time, as the runtime runs it.
    for i in range(min(len(xv), 64)):
        one = session.run(["gain"], {"x": xv[i : i + 1]})[0]
        worst = max(worst, close(one, ref[i : i + 1]))
    if worst > TOLERANCE:
        raise SystemExit(f"{name}: onnxruntime differs from PyTorch by {worst:.2e} > {TOLERANCE}")

    rows = golden_rows(c, val)
    gx = c.x[rows]
    gy = session.run(["gain"], {"x": gx})[0]
    with torch.no_grad():
        gt = model(torch.from_numpy(gx)).numpy()
    if close(gy, gt) > TOLERANCE:
        raise SystemExit(f"{name}: golden outputs differ from PyTorch by {close(gy, gt):.2e}")
    golden = {
        "input": [float(v) for v in gx.reshape(-1)],
        "output": [float(v) for v in gy.reshape(-1)],
    }
    (out / f"{name}.golden.json").write_text(json.dumps(golden) + "\n")

    v, d = metrics["validation"], metrics["decisions"]

    def r(x, k=4):
        return None if x is None else round(x, k)

    card = {
        "name": name,
        "version": version,
        "kind": "gate",
        "architecture": metrics["architecture"],
        "parameters": parameter_count(model),
        "features_version": c.manifest["features_version"],
        "n_inputs": data.GATE_INPUTS,
        "input_names": c.input_names,
        "input": {"name": "x", "shape": ["batch", data.GATE_INPUTS]},
        "output": {"name": "gain", "shape": ["batch"]},
        "output_units": "expected change of the final M1 (points) if the candidate is delivered",
        "data": data.summary(c),
        "metrics": {
            "split": split,
            "val_rmse": r(v["rmse"]),
            "val_mae": r(v["mae"]),
            "val_rmse_constant_baseline": r(v["rmse_constant_baseline"]),
            "val_rmse_noise_floor": r(v["rmse_noise_floor"]),
            "val_pearson": r(v["pearson"]),
            "val_spearman": r(v["spearman"]),
            "val_mean_gain_delivered": r(d["delivered"]["mean_gain"]),
            "val_mean_gain_delivered_ci95": d["delivered"]["ci95"],
            "val_delivered": d["delivered"]["candidates"],
            "val_mean_gain_held_back": r(d["held_back"]["mean_gain"]),
            "val_mean_gain_held_back_ci95": d["held_back"]["ci95"],
            "val_held_back": d["held_back"]["candidates"],
            "train_rmse": r(metrics["train_metrics"]["rmse"]),
            "epochs": metrics["epochs"],
            "loss": metrics["loss"],
            "onnxruntime_max_error": worst,
        },
        "golden_vectors": len(rows),
        "seed": metrics["seed"],
        "torch_version": torch.__version__,
        "opset": OPSET,
    }
    (out / f"{name}.json").write_text(json.dumps(card, indent=1) + "\n")
    return card


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--run", type=Path, required=True)
    p.add_argument("--data", type=Path, required=True, help="the npz the run was trained on")
    p.add_argument("--name", default="advisor-gate")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--version", type=int, default=CARD_VERSION, help="the model's version in its card")
    a = p.parse_args()
    card = export(a.run, a.data, a.name, a.out, a.version)
    print(json.dumps({"name": card["name"], "parameters": card["parameters"], **card["metrics"]}))


if __name__ == "__main__":
    main()
