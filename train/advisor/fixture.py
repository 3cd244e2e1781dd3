"""A synthetic gate data set in the layout of `usar advisor data`, for tests
only: the pipeline's own tests and the runtime crate's fixture model
(`forecast/tests/fixtures/make_gate_fixture.sh`). Never train a shipped
model on it.

    python -m advisor.fixture --out /tmp/gate-fixture.npz

The gain is a made-up function of the candidate's type, its receiver's role
and the time left, plus per-seed noise, so a model that learns anything
shows it: some types help, some hurt, and help fades as the mission ends.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from . import data

FEATURE_NAMES = [
    "medic_x", "medic_z", "engineer_x", "engineer_z", "transporter_x", "transporter_z",
    "ratio_unvisited", "time_in_seconds",
    "regular_discovered", "regular_moved", "regular_stabilized", "regular_signaled", "regular_evacuated",
    "critical_discovered", "critical_moved", "critical_stabilized", "critical_signaled", "critical_evacuated",
]
TYPE_NAMES = [
    "critical_waiting", "left_behind", "rubble_blocking", "trapped", "marker_unacted",
    "unanswered_help", "beeps_ignored", "late_evacuation", "projection",
]
ROLE_NAMES = ["medic", "engineer", "transporter"]
MISSIONS = ["saturn-a", "saturn-b"]

# The made-up truth: gain = TYPE_GAIN[type] * (time left / 900 s) + ROLE_GAIN[role].
TYPE_GAIN = np.array([30.0, 12.0, 6.0, -8.0, 0.0, -12.0, 9.0, 16.0, -3.0], np.float32)
ROLE_GAIN = np.array([2.0, -2.0, 0.0], np.float32)
MISSION_S = 900.0


def expected_gain(x: np.ndarray) -> np.ndarray:
    """The fixture's true expected gain of inputs [N, 30]."""
    t = x[:, data.N_FEATURES :data.N_FEATURES + data.N_TYPES].argmax(1)
    r = x[:, data.N_FEATURES + data.N_TYPES :].argmax(1)
    left = np.clip(1.0 - x[:, 7] / MISSION_S, 0.0, 1.0)
    return TYPE_GAIN[t] * left + ROLE_GAIN[r]


def make(episodes: int = 40, per_episode: int = 50, seeds: int = 4, noise: float = 4.0,
         seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    n = episodes * per_episode
    x = np.zeros((n, data.GATE_INPUTS), np.float32)
    episode = np.repeat(np.arange(episodes, dtype=np.int32), per_episode)
    mission = (episode % len(MISSIONS)).astype(np.int32)
    step = np.zeros(n, np.int32)
    for e in range(episodes):
        rows = slice(e * per_episode, (e + 1) * per_episode)
        steps = np.sort(rng.integers(1, 3600, size=per_episode)).astype(np.int32)
        step[rows] = steps
        t = steps / 4.0
        pos = rng.uniform([-2225, -11] * 3, [-2087, 61] * 3, size=(per_episode, 6))
        counts = np.cumsum(rng.uniform(size=(per_episode, 10)) < 0.2, axis=0)
        x[rows, 0:6] = pos
        x[rows, 6] = np.clip(1.0 - t / MISSION_S - 0.05 * rng.uniform(size=per_episode), 0, 1)
        x[rows, 7] = t
        x[rows, 8:18] = counts
    x[np.arange(n), data.N_FEATURES + rng.integers(0, data.N_TYPES, n)] = 1.0
    x[np.arange(n), data.N_FEATURES + data.N_TYPES + rng.integers(0, data.N_ROLES, n)] = 1.0
    gain_seeds = (expected_gain(x)[:, None] + rng.normal(0, noise, size=(n, seeds))).astype(np.float32)
    return {
        "x": x,
        "gain": gain_seeds.mean(axis=1).astype(np.float32),
        "gain_seeds": gain_seeds,
        "mission": mission,
        "episode": episode,
        "step": step,
    }


def manifest(arrays: dict[str, np.ndarray], seed: int) -> dict:
    return {
        "source": "train/advisor/fixture.py: synthetic test fixture, not simulator data",
        "features_version": data.FEATURES_VERSION,
        "feature_names": FEATURE_NAMES,
        "intervention_types": TYPE_NAMES,
        "roles": ROLE_NAMES,
        "missions": MISSIONS,
        "continuation_seeds": int(arrays["gain_seeds"].shape[1]),
        "seed": seed,
    }


def write(out: Path, seed: int = 0, **kw) -> Path:
    arrays = make(seed=seed, **kw)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out, **arrays)
    data.manifest_path(out).write_text(json.dumps(manifest(arrays, seed), indent=1) + "\n")
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument("--per-episode", type=int, default=50)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    print(write(a.out, a.seed, episodes=a.episodes, per_episode=a.per_episode))


if __name__ == "__main__":
    main()
