"""The training example (python/examples/train_graph.py) and the README's short
version of it, for a few updates, where PyTorch is installed
(python/requirements-examples.txt; the CI test venv has no torch, so these skip
there)."""

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

import usar

torch = pytest.importorskip("torch")

PYTHON = Path(__file__).resolve().parents[1]
EXAMPLE = PYTHON / "examples" / "train_graph.py"
README = PYTHON / "README.md"


def load_example():
    spec = importlib.util.spec_from_file_location("train_graph", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_example_trains_and_evaluates():
    tg = load_example()
    args = tg.parse_args(
        ["--updates", "6", "--envs", "8", "--rollout", "8", "--max-steps", "16",
         "--eval-episodes", "5", "--log-every", "2"]
    )
    torch.manual_seed(args.seed)
    probe = usar.VecGraphEnv(n_envs=1, **tg.env_kwargs(args))
    policy = tg.Policy(tg.agent_obs(probe).shape[-1], probe.n_actions)
    m1, ret = tg.evaluate(policy, args)
    assert m1.shape == ret.shape == (5,) and (m1 >= 0).all() and np.isfinite(ret).all()
    # Evaluation is deterministic: the same episodes and action draws.
    m1_again, ret_again = tg.evaluate(policy, args)
    np.testing.assert_array_equal(m1, m1_again)
    np.testing.assert_array_equal(ret, ret_again)
    before = [p.detach().clone() for p in policy.parameters()]
    history = tg.train(policy, args, log=None)
    assert [u for u, _ in history] == [2, 4, 6]  # 16-step episodes end every 2 updates of 8 steps
    assert all(np.isfinite(m) for _, m in history)
    assert any(not torch.equal(a, b) for a, b in zip(before, policy.parameters()))
    tg.evaluate(policy, args)


@pytest.mark.parametrize("reward", ["team", "own"])
def test_example_main_prints_both_evaluations(capsys, reward):
    load_example().main(
        ["--updates", "2", "--envs", "4", "--rollout", "4", "--max-steps", "20", "--eval-episodes", "3",
         "--reward", reward]
    )
    out = capsys.readouterr().out
    assert re.search(r"^untrained: M1 [\d.]+ ± [\d.]+, team return", out, re.M)
    assert re.search(r"^trained: +M1 [\d.]+ ± [\d.]+, team return", out, re.M)


def test_readme_training_snippet_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    code = next(b for b in blocks if "torch.optim" in b)
    short, n = re.subn(r"for update in range\(\d+\)", "for update in range(3)", code)
    assert n == 1, "the README's training loop is no longer `for update in range(...)`"
    exec(compile(short, str(README), "exec"), {"__name__": "readme"})
