#!/usr/bin/env python3
"""onnxruntime on a forecasting model, for `usar bench forecast` (which runs
this script when `import onnxruntime` works and compares its figures and
output with tract's).

    python3 forecast/bench/ort_bench.py MODEL.onnx INPUT.json ITERS

INPUT.json is a flat list of 1620 floats (1×90×18). Prints one JSON line:
{"version", "threads", "load_ms", "forecast_ms": {"median", "p95", "iters"}, "output": [90]}.
One intra-op thread, as tract runs on one.
"""

import json
import sys
import time

import numpy as np
import onnxruntime as ort


def main():
    model, input_path, iters = sys.argv[1], sys.argv[2], int(sys.argv[3])
    with open(input_path) as f:
        x = np.asarray(json.load(f), dtype=np.float32).reshape(1, 90, 18)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    start = time.perf_counter()
    sess = ort.InferenceSession(model, opts, providers=["CPUExecutionProvider"])
    load_ms = (time.perf_counter() - start) * 1e3
    name = sess.get_inputs()[0].name
    out = sess.run(None, {name: x})[0]
    times = []
    for _ in range(iters):
        t = time.perf_counter()
        sess.run(None, {name: x})
        times.append((time.perf_counter() - t) * 1e3)
    times.sort()
    print(json.dumps({
        "version": ort.__version__,
        "threads": 1,
        "load_ms": load_ms,
        "forecast_ms": {
            "median": times[len(times) // 2],
            "p95": times[min(len(times) - 1, int(len(times) * 0.95))],
            "iters": iters,
        },
        "output": [float(v) for v in out.reshape(-1)],
    }))


if __name__ == "__main__":
    main()
