"""Pieces the training packages (``il``, ``marl``) share: the seed a run draws
from the OS entropy when none is given, and A2C's command-line arguments.

Seeds are drawn as every other producer of the project draws them,
``usar_core::seed::parent_from_entropy`` on eight bytes of OS entropy
(below 2^53, so a seed survives JSON and JavaScript numbers exactly); an
older ``usar`` build without that function falls back to 53 random bits.
"""

from __future__ import annotations

import argparse
import secrets

import usar


def entropy_seed() -> int:
    """A run's seed from the operating system's entropy (appendix B), recorded with the run."""
    draw = getattr(getattr(usar, "_usar", None), "parent_from_entropy", None)
    if draw is not None:
        return int(draw(secrets.token_bytes(8)))
    return secrets.randbits(53)


def add_a2c_args(p: argparse.ArgumentParser, steps: int, eval_every: int) -> argparse.ArgumentParser:
    """A2C with GAE as in chapter 4: gamma 0.7, lambda 1, Adam 1e-4, batches of
    ``envs`` x ``rollout`` joint steps; the loss weights and clipping are ours."""
    p.add_argument("--steps", type=int, default=steps, help="joint environment steps")
    p.add_argument("--envs", type=int, default=8)
    p.add_argument("--rollout", type=int, default=25)
    p.add_argument("--lr", type=float, default=1e-4)
    p.add_argument("--gamma", type=float, default=0.7)
    p.add_argument("--lam", type=float, default=1.0)
    p.add_argument("--reward-scale", type=float, default=10.0)
    p.add_argument("--entropy-coef", type=float, default=0.01)
    p.add_argument("--value-coef", type=float, default=0.5)
    p.add_argument("--max-grad-norm", type=float, default=1.0)
    p.add_argument("--eval-every", type=int, default=eval_every)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=None, help="default: drawn from the OS entropy")
    return p
