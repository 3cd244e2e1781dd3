"""Checks of the gate pipeline on the synthetic fixture (no simulator data):
`python -m unittest advisor.test_advisor` in train/ (about a minute on 2 cores)."""

from __future__ import annotations

import argparse
import json
import tempfile
import unittest
from pathlib import Path

import numpy as np
import onnxruntime as ort
import torch

from . import data, evaluate, export, fixture, train
from .model import GateMLP, parameter_count


def train_args(npz: Path, out: Path, **kw) -> argparse.Namespace:
    argv = ["--data", str(npz), "--out", str(out), "--seed", "1", "--epochs", "15"]
    for k, v in kw.items():
        argv += [f"--{k.replace('_', '-')}", str(v)]
    return train.parser().parse_args(argv)


class Data(unittest.TestCase):
    def setUp(self) -> None:
        self.dir = tempfile.TemporaryDirectory()
        self.npz = fixture.write(Path(self.dir.name) / "gate.npz", episodes=10, per_episode=20)

    def tearDown(self) -> None:
        self.dir.cleanup()

    def rewrite(self, **changes) -> None:
        z = dict(np.load(self.npz))
        z.update(changes)
        np.savez(self.npz, **z)

    def test_loads_the_layout_and_names_from_the_manifest(self) -> None:
        c = data.load(self.npz)
        self.assertEqual(len(c), 200)
        self.assertEqual(c.input_names[:18], fixture.FEATURE_NAMES)
        self.assertEqual(c.type_names, ["type_" + n for n in fixture.TYPE_NAMES])
        self.assertEqual(c.role_names, ["role_" + n for n in fixture.ROLE_NAMES])
        np.testing.assert_array_equal(c.x[np.arange(len(c)), 18 + c.types()], 1.0)

    def test_refuses_data_that_does_not_fit(self) -> None:
        m = json.loads(data.manifest_path(self.npz).read_text())
        for change, needle in (({"features_version": 2}, "features_version 2"),
                               ({"roles": ["medic", "engineer"]}, "names 29 inputs")):
            bad = {**m, **change}
            data.manifest_path(self.npz).write_text(json.dumps(bad))
            with self.assertRaisesRegex(ValueError, needle):
                data.load(self.npz)
        data.manifest_path(self.npz).write_text(json.dumps(m))
        z = dict(np.load(self.npz))
        self.rewrite(gain=z["gain"] + 1.0)
        with self.assertRaisesRegex(ValueError, "mean of gain_seeds"):
            data.load(self.npz)
        x = z["x"].copy()
        x[3, 18:27] = 0.0
        self.rewrite(x=x, gain=z["gain"])
        with self.assertRaisesRegex(ValueError, "row 3: the type one-hot"):
            data.load(self.npz)
        self.rewrite(x=z["x"][:, :29])
        with self.assertRaisesRegex(ValueError, "expected \\[N, 30\\]"):
            data.load(self.npz)

    def test_the_split_keeps_each_episode_on_one_side(self) -> None:
        c = data.load(self.npz)
        tr, va = data.split_by_episode(c, 0.3, seed=5)
        self.assertEqual(len(tr) + len(va), len(c))
        keys = c.episode_keys()
        self.assertFalse(set(keys[tr]) & set(keys[va]))
        self.assertEqual(len(set(keys[va])), 3)
        tr2, va2 = data.split_by_episode(c, 0.3, seed=5)
        np.testing.assert_array_equal(va, va2)
        self.assertFalse(np.array_equal(va, data.split_by_episode(c, 0.3, seed=6)[1]))


class Metrics(unittest.TestCase):
    def test_decision_groups_and_bootstrap(self) -> None:
        pred = np.array([1.0, -1.0, 2.0, -0.5, 0.0, 3.0])
        gain = np.array([4.0, -2.0, 2.0, 1.0, -3.0, 6.0])
        d = evaluate.decisions(pred, gain)
        self.assertEqual(d["delivered"]["candidates"], 3)
        self.assertAlmostEqual(d["delivered"]["mean_gain"], 4.0)
        self.assertEqual(d["held_back"]["candidates"], 3)  # pred 0 is held back
        self.assertAlmostEqual(d["held_back"]["mean_gain"], -4.0 / 3)
        self.assertAlmostEqual(d["delivered_minus_held_back"]["mean_gain"], 4.0 + 4.0 / 3)
        lo, hi = d["delivered"]["ci95"]
        self.assertTrue(lo <= 4.0 <= hi and lo >= 2.0 and hi <= 6.0)
        self.assertEqual(evaluate.decisions(pred, gain), d)  # seeded
        self.assertAlmostEqual(d["gated_total_per_candidate"], 12.0 / 6)

    def test_an_empty_group_has_no_mean(self) -> None:
        d = evaluate.decisions(np.full(5, -1.0), np.arange(5.0))
        self.assertEqual(d["delivered"]["candidates"], 0)
        self.assertIsNone(d["delivered"]["mean_gain"])
        self.assertIsNone(d["delivered"]["ci95"])
        self.assertIsNone(d["delivered_minus_held_back"]["ci95"])

    def test_correlations_and_noise_floor(self) -> None:
        a = np.array([1.0, 2.0, 3.0, 4.0])
        self.assertAlmostEqual(evaluate.pearson(a, 2 * a + 1), 1.0)
        self.assertAlmostEqual(evaluate.spearman(a, a**3), 1.0)
        self.assertIsNone(evaluate.pearson(a, np.ones(4)))
        seeds = np.array([[0.0, 2.0], [1.0, 1.0]])  # variances 2 and 0, K = 2
        self.assertAlmostEqual(evaluate.noise_floor(seeds), np.sqrt((2 / 2 + 0) / 2))


class Model(unittest.TestCase):
    def test_normalization_is_inside_the_model(self) -> None:
        torch.manual_seed(0)
        m = GateMLP().eval()
        x = torch.randn(4, 30)
        with torch.no_grad():
            before = m(x)
            m.set_normalization(np.full(30, 5.0), np.full(30, 2.0), 3.0, 10.0)
            after = m(x * 2 + 5)
        torch.testing.assert_close(after, before * 10 + 3)
        self.assertEqual(parameter_count(m), 30 * 64 + 64 + 64 * 64 + 64 + 64 + 1)


class Pipeline(unittest.TestCase):
    """Fixture data → training → export, as reproduce.sh runs it."""

    @classmethod
    def setUpClass(cls) -> None:
        torch.set_num_threads(1)
        cls.dir = tempfile.TemporaryDirectory()
        d = Path(cls.dir.name)
        cls.npz = fixture.write(d / "gate.npz")
        cls.result = train.train(train_args(cls.npz, d / "run", results=d / "results"))
        cls.card = export.export(d / "run", cls.npz, "gate-test", d / "models")
        cls.d = d

    @classmethod
    def tearDownClass(cls) -> None:
        cls.dir.cleanup()

    def test_training_learns_the_fixtures_gain(self) -> None:
        v = self.result["validation"]
        self.assertGreater(v["pearson"], 0.8)
        self.assertLess(v["rmse"], 0.6 * v["rmse_constant_baseline"])
        d = self.result["decisions"]
        self.assertGreater(d["delivered"]["mean_gain"], 0)
        self.assertLess(d["held_back"]["mean_gain"], 0)
        self.assertGreater(d["delivered_minus_held_back"]["ci95"][0], 0)

    def test_normalization_comes_from_the_training_split_only(self) -> None:
        c = data.load(self.npz)
        tr, _ = data.split_by_episode(c, 0.2, 0)
        state = torch.load(self.d / "run" / "model.pt", weights_only=True)
        np.testing.assert_allclose(state["x_mean"].numpy(), c.x[tr].mean(0), rtol=1e-5, atol=1e-4)
        self.assertAlmostEqual(float(state["y_mean"]), float(c.gain[tr].mean()), places=4)

    def test_results_are_written(self) -> None:
        r = json.loads((self.d / "results" / "gate.json").read_text())
        self.assertEqual(r["decisions"]["resamples"], 4000)
        self.assertEqual(r["decisions"]["bootstrap_seed"], 0)
        md = (self.d / "results" / "gate.md").read_text()
        self.assertIn("delivered by the gate", md)
        self.assertIn("critical_waiting", md)

    def test_export_writes_a_card_and_golden_vectors_onnxruntime_reproduces(self) -> None:
        models = self.d / "models"
        card = json.loads((models / "gate-test.json").read_text())
        self.assertEqual(card["kind"], "gate")
        self.assertEqual(card["n_inputs"], 30)
        self.assertEqual(card["input_names"], fixture.FEATURE_NAMES + ["type_" + n for n in fixture.TYPE_NAMES]
                         + ["role_" + n for n in fixture.ROLE_NAMES])
        self.assertEqual(card["features_version"], 1)
        self.assertEqual(card["parameters"], self.result["parameters"])
        self.assertEqual(card["data"]["candidates"], 2000)
        g = json.loads((models / "gate-test.golden.json").read_text())
        x = np.array(g["input"], np.float32).reshape(-1, 30)
        self.assertEqual(len(x), card["golden_vectors"])
        # Every type the validation split has appears in the golden inputs.
        self.assertEqual(len(set(x[:, 18:27].argmax(1))), 9)
        s = ort.InferenceSession(str(models / "gate-test.onnx"))
        self.assertEqual([i.name for i in s.get_inputs()], ["x"])
        np.testing.assert_allclose(s.run(["gain"], {"x": x})[0], g["output"], atol=1e-5)
        # The batch is free: one candidate at a time gives the same numbers.
        one = s.run(["gain"], {"x": x[:1]})[0]
        self.assertEqual(one.shape, (1,))
        self.assertAlmostEqual(float(one[0]), g["output"][0], places=4)


if __name__ == "__main__":
    unittest.main()
