"""Fast checks of the models (no data needed): `python -m unittest forecast.test_forecast` in train/."""

from __future__ import annotations

import tempfile
import unittest
from pathlib import Path

import numpy as np
import onnxruntime as ort
import torch

from .models import StepwiseMLP, TransformerForecaster, parameter_count


class Models(unittest.TestCase):
    def setUp(self) -> None:
        torch.manual_seed(0)
        torch.set_num_threads(1)

    def test_parameter_counts_match_the_thesis_ratio(self) -> None:
        t, m = parameter_count(TransformerForecaster()), parameter_count(StepwiseMLP())
        self.assertEqual((t, m), (51265, 18113))
        self.assertAlmostEqual(1 - m / t, 0.65, delta=0.01)

    def test_outputs_depend_only_on_windows_so_far(self) -> None:
        for model in (TransformerForecaster().eval(), StepwiseMLP().eval()):
            x = torch.randn(2, 90, 18) * 10
            cut = x.clone()
            cut[:, 30:] = 0
            with torch.no_grad():
                torch.testing.assert_close(model(x)[:, :30], model(cut)[:, :30])

    def test_normalization_is_inside_the_model(self) -> None:
        model = StepwiseMLP().eval()
        x = torch.randn(1, 90, 18)
        with torch.no_grad():
            before = model(x)
            model.set_normalization(np.full(18, 5.0), np.full(18, 2.0), 100.0, 50.0)
            after = model((x * 2 + 5))
        torch.testing.assert_close(after, before * 50 + 100)

    def test_onnx_matches_pytorch(self) -> None:
        model = TransformerForecaster().eval()
        x = torch.randn(1, 90, 18)
        with tempfile.TemporaryDirectory() as d:
            path = Path(d) / "m.onnx"
            torch.onnx.export(model, (x,), str(path), input_names=["features"], output_names=["m1"],
                              opset_version=17, dynamo=False)
            got = ort.InferenceSession(str(path)).run(["m1"], {"features": x.numpy()})[0]
        with torch.no_grad():
            np.testing.assert_allclose(got, model(x).numpy(), atol=1e-5)


if __name__ == "__main__":
    unittest.main()
