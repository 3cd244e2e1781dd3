"""Feature sets written by `usar features` / `usar generate --features`.

An npz holds the window-end rows of many missions concatenated (`offsets`
says where each mission starts); `load` turns it into per-mission arrays of
fixed shape, the shape the models and the ONNX contract use.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

N_FEATURES = 18
WINDOW_STEPS = 40
WINDOWS = 90

FEATURE_NAMES = [  # as the manifest names them (usar_core::features::FEATURE_NAMES)
    "medic_x", "medic_z", "engineer_x", "engineer_z", "transporter_x", "transporter_z",
    "ratio_unvisited", "time_in_seconds",
    "regular_discovered", "regular_moved", "regular_stabilized", "regular_signaled", "regular_evacuated",
    "critical_discovered", "critical_moved", "critical_stabilized", "critical_signaled", "critical_evacuated",
]


@dataclass
class Missions:
    """Missions of one data set, at window ends."""

    name: str
    x: np.ndarray  # float32 [M, 90, 18], raw features
    m1: np.ndarray  # float32 [M, 90], score at the window end
    m1_ahead: np.ndarray  # float32 [M, 90], score 60 s after the window end
    m1_final: np.ndarray  # float32 [M]
    manifest: dict

    def __len__(self) -> int:
        return len(self.x)

    def targets(self, kind: str) -> np.ndarray:
        """Per-window targets [M, 90]: the final M1 (long) or M1 60 s ahead (short)."""
        if kind == "long":
            return np.repeat(self.m1_final[:, None], WINDOWS, axis=1)
        if kind == "short":
            return self.m1_ahead
        raise ValueError(f"unknown kind {kind!r} (long or short)")

    def rows(self) -> np.ndarray:
        """All window-end rows, [M * 90, 18]."""
        return self.x.reshape(-1, N_FEATURES)

    def seeds(self) -> list:
        return [log.get("seed") for log in self.manifest.get("logs", [])]


def load(path: str | Path, name: str | None = None) -> Missions:
    path = Path(path)
    z = np.load(path)
    feats, offsets, step = z["features"], z["offsets"], z["step"]
    if feats.shape[1] != N_FEATURES:
        raise ValueError(f"{path}: {feats.shape[1]} features, expected {N_FEATURES}")
    manifest_path = path.with_suffix(".manifest.json")
    manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else {}
    if manifest.get("features_version", 1) != 1:
        raise ValueError(f"{path}: features_version {manifest['features_version']}, expected 1")
    if manifest.get("feature_names", FEATURE_NAMES) != FEATURE_NAMES:
        raise ValueError(f"{path}: feature names {manifest['feature_names']} differ from {FEATURE_NAMES}")
    n = len(offsets) - 1
    x = np.zeros((n, WINDOWS, N_FEATURES), np.float32)
    m1 = np.zeros((n, WINDOWS), np.float32)
    ahead = np.zeros((n, WINDOWS), np.float32)
    for m in range(n):
        lo, hi = int(offsets[m]), int(offsets[m + 1])
        keep = step[lo:hi] % WINDOW_STEPS == 0
        rows = np.flatnonzero(keep) + lo
        if len(rows) == 0:
            raise ValueError(f"{path}: mission {m} has no window-end rows")
        rows = rows[:WINDOWS]
        k = len(rows)
        x[m, :k], m1[m, :k], ahead[m, :k] = feats[rows], z["m1"][rows], z["m1_ahead"][rows]
        if k < WINDOWS:
            # A mission that stopped early keeps its last state (score unchanged).
            x[m, k:], m1[m, k:], ahead[m, k:] = x[m, k - 1], m1[m, k - 1], m1[m, k - 1]
            x[m, k:, 7] = (np.arange(k, WINDOWS) + 1) * WINDOW_STEPS / 4.0
    return Missions(name or path.stem, x, m1, ahead, z["m1_final"].astype(np.float32), manifest)


def concat(name: str, *sets: Missions) -> Missions:
    logs = [log for s in sets for log in s.manifest.get("logs", [])]
    return Missions(
        name,
        np.concatenate([s.x for s in sets]),
        np.concatenate([s.m1 for s in sets]),
        np.concatenate([s.m1_ahead for s in sets]),
        np.concatenate([s.m1_final for s in sets]),
        {"logs": logs, "parts": [s.name for s in sets]},
    )
