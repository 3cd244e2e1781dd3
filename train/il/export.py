"""Exports a grid policy to ONNX (opset 17) with its model card and golden vectors.

    python -m il.export --run il/runs/ft-fixed-soft --name teammate-grid-top-left --out ../static/models

NAME.onnx: input ``obs`` float32 [batch, 17, 28, 6], one agent's raw
``GridEnv`` observation (``usar_core::grid::DenseObs`` channel values, not
normalized: the network divides by each channel's maximum), output
``logits`` float32 [batch, 10] over ``usar_core::grid::Action::ALL``; the
caller masks invalid actions (the simulator's action mask) and samples or
takes the argmax. NAME.golden.json: observations of evaluation episodes
(flat, row-major) and onnxruntime's logits for them; onnxruntime must agree
with PyTorch to 1e-5 of the logits' scale before anything is written.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import torch

import usar

from .common import CH, COLS, N_ACTIONS, ROWS, GridNet, PolicyOnly

OPSET = 17
TOLERANCE = 1e-5
GOLDEN_VECTORS = 16


def close(a, b) -> float:
    return float(np.abs(a - b).max() / max(1.0, float(np.abs(b).max())))


def golden_obs(config: dict, seed: int, n: int) -> np.ndarray:
    """Observations of one random-play episode, evenly spaced, all three agents."""
    env = usar.GridEnv(config=config)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed % (1 << 63))
    got = []
    for t in range(400):
        if t % (400 // (n // 3 + 1)) == 0:
            got += [obs[a]["observation"] for a in env.possible_agents]
        obs, *_ = env.step({a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.possible_agents})
        if not env.agents:
            break
    return np.stack(got[:n]).astype(np.float32)


def longer_eval(run: Path) -> dict | None:
    """RUN/eval.json (``il.evaluate``): more episodes, sampled and greedy."""
    f = run / "eval.json"
    if not f.exists():
        return None
    e = json.loads(f.read_text())
    return {k: e[k] for k in ("episodes", "seed", "resamples")} | {
        mode: {k: v for k, v in e[mode].items() if isinstance(v, dict)} for mode in ("sampled", "greedy")}


def comparison(results: Path | None, config_name: str) -> dict | None:
    """This configuration's final M1 per method from il-results.json (``il.plots``)."""
    if results is None:
        return None
    for row in json.loads(results.read_text()):
        if row["config"] == config_name:
            out = {k: {"m1": v["final"]["m1"], **({"m1_greedy": v["greedy"]["m1"]} if v.get("greedy") else {}),
                       "seed": v["seed"], "updates": v.get("updates"), "budget": v.get("budget"), "budget_unit": v.get("budget_unit")}
                   for k, v in row.items() if isinstance(v, dict) and "final" in v}
            if row.get("expert"):
                out["expert"] = {"m1": row["expert"]["m1"], "episodes": row["expert"]["episodes"]}
            return {"source": str(results.name), "config": config_name, "methods": out}
    return None


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run", type=Path, required=True)
    p.add_argument("--name", default="teammate-grid-top-left")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--results", type=Path, default=None, help="il-results.json, quoted in the card")
    a = p.parse_args(argv)
    metrics = json.loads((a.run / "metrics.json").read_text())
    net = GridNet()
    net.load_state_dict(torch.load(a.run / "model.pt", weights_only=True))
    net.eval()
    model = PolicyOnly(net).eval()
    a.out.mkdir(parents=True, exist_ok=True)
    path = a.out / f"{a.name}.onnx"
    torch.onnx.export(model, (torch.zeros(1, ROWS, COLS, CH),), str(path), input_names=["obs"], output_names=["logits"],
                      dynamic_axes={"obs": {0: "batch"}, "logits": {0: "batch"}}, opset_version=OPSET,
                      do_constant_folding=True, dynamo=False)
    onnx.checker.check_model(onnx.load(str(path)))
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    x = golden_obs(metrics["config"], 12345, GOLDEN_VECTORS)
    with torch.no_grad():
        ref = model(torch.from_numpy(x)).numpy()
    got = sess.run(["logits"], {"obs": x})[0]
    worst = close(got, ref)
    for i in range(len(x)):
        worst = max(worst, close(sess.run(["logits"], {"obs": x[i : i + 1]})[0], ref[i : i + 1]))
    if worst > TOLERANCE:
        raise SystemExit(f"onnxruntime differs from PyTorch by {worst:.2e}")
    (a.out / f"{a.name}.golden.json").write_text(json.dumps({"input": [float(v) for v in x.reshape(-1)],
                                                             "output": [float(v) for v in got.reshape(-1)]}) + "\n")
    final = metrics["evals"][-1]
    card = {
        "name": a.name,
        "version": 1,
        "kind": "grid-policy",
        "architecture": "obs / channel max -> Conv3x3(6->16) -> ReLU -> Conv3x3(16->32) -> ReLU -> Conv17x28(32->32) -> ReLU -> Conv1x1(32->10) -> logits (appendix B.2)",
        "parameters": int(sum(p.numel() for p in model.parameters())),
        "input": {"name": "obs", "shape": ["batch", ROWS, COLS, CH], "dtype": "float32",
                  "meaning": "one agent's GridEnv observation (DenseObs channels: object, state, agent, heading, carried, marker), raw values"},
        "output": {"name": "logits", "shape": ["batch", N_ACTIONS], "actions": usar.grid.ACTION_NAMES,
                   "use": "mask with the simulator's action mask, then sample (the evaluation below) or argmax"},
        "map": {"mission": metrics["config"]["mission"], "region": metrics["config"]["region"],
                "grid": [ROWS, COLS], "runs_on": "the top-left region only: the input is the 17 x 28 crop and the grid-sized convolution fixes it"},
        "training": {"kind": metrics["kind"], "config_name": metrics["config_name"], "config": metrics["config"],
                     "seed": metrics["seed"], "wall_s": metrics["wall_s"], "args": metrics["args"]},
        "metrics": {"eval_episodes": 10, "eval_seed": metrics["eval_seed"], **{k: final[k] for k in final if isinstance(final[k], dict)},
                    "onnxruntime_max_error": worst},
        # Added fields: the budget, the greedy (argmax) evaluation of the same
        # episodes, the validation fit, and the other methods on this configuration.
        "budget": {"updates": metrics.get("updates", metrics.get("batches")), "samples": metrics.get("samples"),
                   "steps": metrics.get("steps"), "init": metrics.get("init"), "prior": metrics.get("prior"),
                   "data_episodes": metrics.get("data_episodes"), "data_seed": metrics.get("data_seed"),
                   "split_seed": metrics.get("split_seed"),
                   "wall_s_total": round(metrics["wall_s"] + ((metrics.get("prior") or {}).get("wall_s") or 0), 1)},
        "metrics_greedy": metrics.get("greedy"),
        "action_selection": ("sample from the masked softmax: with argmax actions a memoryless policy that picks `still` "
                             "in some state stays there (metrics_greedy)"
                             if (metrics.get("greedy") or {}).get("m1", {}).get("mean", 1) < final["m1"]["mean"] else None),
        "validation": {k: final[k] for k in ("val_nll", "val_acc", "train_nll", "train_acc") if k in final},
        "comparison": comparison(a.results, metrics["config_name"]),
        "evaluation": longer_eval(a.run),
        "golden_vectors": len(x),
        "torch_version": torch.__version__,
        "opset": OPSET,
    }
    (a.out / f"{a.name}.json").write_text(json.dumps(card, indent=1) + "\n")
    print(json.dumps({"name": a.name, "parameters": card["parameters"], "onnxruntime_max_error": worst,
                      "m1": final["m1"]}))


if __name__ == "__main__":
    main()
