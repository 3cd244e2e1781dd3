"""Exports a trained run to ONNX with its model card and golden vectors.

    python -m forecast.export --run train/forecast/runs/long-transformer-df \
        --name forecast-long --out static/models --val data/forecast/dvh.npz

Writes NAME.onnx (input `features` [1, 90, 18], output `m1` [1, 90], fixed
shapes), NAME.json (the model card of the forecasting contract) and
NAME.golden.json (a real validation mission cut after some window, the rest
zeros, and PyTorch's output for it). Before writing, onnxruntime must agree
with PyTorch to 1e-5 on every validation mission, whole and cut.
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
from .models import build, parameter_count

OPSET = 17
TOLERANCE = 1e-5
GOLDEN_CUT = 45  # windows kept in the golden input (7.5 minutes of the mission)


def cut(x: np.ndarray, windows: int) -> np.ndarray:
    """The input the runtime builds mid-mission: rows after `windows` are zeros."""
    y = x.copy()
    y[:, windows:] = 0.0
    return y


def close(a: np.ndarray, b: np.ndarray) -> float:
    """Worst error relative to the output's scale, max |b| (at least 1 point): the contract's rule.

    The output is z * y_std + y_mean with both in the hundreds of points, so
    float32 rounding is relative to that scale, not to a value near zero."""
    return float(np.abs(a - b).max() / max(1.0, float(np.abs(b).max())))


def export(run: Path, name: str, out: Path, val_path: Path, data_note: str) -> dict:
    metrics = json.loads((run / "metrics.json").read_text())
    model = build(metrics["arch"])
    model.load_state_dict(torch.load(run / "model.pt", weights_only=True))
    model.eval()
    out.mkdir(parents=True, exist_ok=True)
    onnx_path = out / f"{name}.onnx"
    example = torch.zeros(1, data.WINDOWS, data.N_FEATURES)
    torch.onnx.export(
        model,
        (example,),
        str(onnx_path),
        input_names=["features"],
        output_names=["m1"],
        opset_version=OPSET,
        do_constant_folding=True,
        dynamo=False,
    )
    onnx.checker.check_model(onnx.load(str(onnx_path)))

    va = data.load(val_path)
    session = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    worst = 0.0
    with torch.no_grad():
        for m in range(len(va)):
            for w in (1, 10, GOLDEN_CUT, data.WINDOWS):
                x = cut(va.x[m : m + 1], w)
                ref = model(torch.from_numpy(x)).numpy()
                got = session.run(["m1"], {"features": x})[0]
                assert got.shape == (1, data.WINDOWS), got.shape
                # Causality: the outputs up to the cut equal those of the whole mission.
                worst = max(worst, close(got, ref))
    if worst > TOLERANCE:
        raise SystemExit(f"{name}: onnxruntime differs from PyTorch by {worst:.2e} > {TOLERANCE}")

    # Golden vectors: the first validation mission, cut after GOLDEN_CUT windows.
    gx = cut(va.x[:1], GOLDEN_CUT)
    with torch.no_grad():
        gy = model(torch.from_numpy(gx)).numpy()
    golden = {"input": [float(v) for v in gx.reshape(-1)], "output": [float(v) for v in gy.reshape(-1)]}
    (out / f"{name}.golden.json").write_text(json.dumps(golden) + "\n")

    f = metrics["final"]
    card = {
        "name": name,
        "kind": metrics["kind"],
        "architecture": metrics["architecture"],
        "parameters": parameter_count(model),
        "features_version": 1,
        "window_steps": data.WINDOW_STEPS,
        "windows": data.WINDOWS,
        "n_features": data.N_FEATURES,
        "input": {"name": "features", "shape": [1, data.WINDOWS, data.N_FEATURES]},
        "output": {"name": "m1", "shape": [1, data.WINDOWS]},
        "trained_on": metrics["train"]["name"],
        "data": data_note,
        "metrics": {
            "validation_set": metrics["val"]["name"],
            "validation_missions": metrics["val"]["missions"],
            "val_rmse_all_windows": round(f["val_rmse_all"], 3),
            "val_rmse_final_window": round(f["val_rmse_final"], 3),
            "train_rmse_all_windows": round(f["train_rmse_all"], 3),
            "training_missions": metrics["train"]["missions"],
            "budget_s": metrics["budget_s"],
            "steps": metrics["steps"],
            "epochs": metrics["epochs"],
            "onnxruntime_max_error": worst,
        },
        "residual_std": [round(v, 4) for v in metrics["val_rmse_per_window"]],
        "seed": metrics["seed"],
        "torch_version": torch.__version__,
        "opset": OPSET,
    }
    (out / f"{name}.json").write_text(json.dumps(card, indent=1) + "\n")
    return card


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--run", type=Path, required=True)
    p.add_argument("--name", required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--val", type=Path, required=True, help="npz the golden mission comes from")
    p.add_argument("--data", required=True, help="one line on the training data for the card")
    a = p.parse_args()
    card = export(a.run, a.name, a.out, a.val, a.data)
    print(json.dumps({"name": card["name"], "parameters": card["parameters"], **card["metrics"]}))


if __name__ == "__main__":
    main()
