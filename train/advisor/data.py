"""The gate's training data, as `usar advisor data` writes it.

`gate.npz` holds one row per advisor candidate, taken from snapshots of
rollout episodes:

- `x` float32 [N, 30]: `usar_core::advisor::gate_input` of the candidate (18
  features of the step, the one-hot of its type, the one-hot of its
  receiver's role);
- `gain` float32 [N]: the mean over K continuation seeds of the final M1
  with the intervention delivered minus the final M1 without it;
- `gain_seeds` float32 [N, K]: the K differences that mean is taken over;
- `mission` int32 [N]: index into the manifest's `missions`;
- `episode` int32 [N]: the rollout episode of the snapshot (the unit of the
  train/validation split, so no episode is on both sides);
- `step` int32 [N]: the mission step of the snapshot.

`gate.manifest.json` beside it names the layout (`features_version`, the
feature, type and role names) and how the data was made. `load` checks both
against each other and against the gate's input width.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

N_FEATURES = 18
N_TYPES = 9
N_ROLES = 3
GATE_INPUTS = N_FEATURES + N_TYPES + N_ROLES
FEATURES_VERSION = 1

# Keys a manifest may list the type and role names under, in order of preference.
TYPE_KEYS = ("intervention_types", "types", "kinds")
ROLE_KEYS = ("roles",)


@dataclass
class Candidates:
    """Every candidate of one data set."""

    x: np.ndarray  # float32 [N, 30]
    gain: np.ndarray  # float32 [N]
    gain_seeds: np.ndarray  # float32 [N, K]
    mission: np.ndarray  # int32 [N]
    episode: np.ndarray  # int32 [N]
    step: np.ndarray  # int32 [N]
    manifest: dict
    input_names: list[str]
    path: str

    def __len__(self) -> int:
        return len(self.x)

    @property
    def type_names(self) -> list[str]:
        return self.input_names[N_FEATURES : N_FEATURES + N_TYPES]

    @property
    def role_names(self) -> list[str]:
        return self.input_names[N_FEATURES + N_TYPES :]

    def types(self) -> np.ndarray:
        """Index of each candidate's type, [N]."""
        return self.x[:, N_FEATURES : N_FEATURES + N_TYPES].argmax(axis=1)

    def roles(self) -> np.ndarray:
        """Index of each candidate's receiver role, [N]."""
        return self.x[:, N_FEATURES + N_TYPES :].argmax(axis=1)

    def episode_keys(self) -> np.ndarray:
        """One id per (mission, episode), [N]: the unit of the split."""
        return self.mission.astype(np.int64) * (1 << 32) + self.episode.astype(np.int64)


def _names(manifest: dict, keys: tuple[str, ...], what: str, path: Path) -> list[str]:
    for k in keys:
        if k in manifest:
            return [str(n) for n in manifest[k]]
    raise ValueError(f"{path}: the manifest names no {what} (looked for {', '.join(keys)})")


def input_names(manifest: dict, path: Path | str = "manifest") -> list[str]:
    """The 30 input names in order, as `usar_core::advisor::gate_input_names` lays
    them out: the features, `type_` + each intervention type, `role_` + each role
    (the manifest's `input_names`, or else built from its name lists)."""
    path = Path(path)
    if "input_names" in manifest:
        names = [str(n) for n in manifest["input_names"]]
    else:
        names = (
            _names(manifest, ("feature_names",), "features", path)
            + ["type_" + n for n in _names(manifest, TYPE_KEYS, "intervention types", path)]
            + ["role_" + n for n in _names(manifest, ROLE_KEYS, "roles", path)]
        )
    if len(names) != GATE_INPUTS:
        raise ValueError(f"{path}: the manifest names {len(names)} inputs, the gate takes {GATE_INPUTS}")
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: the manifest's input names repeat: {names}")
    return names


def manifest_path(npz: Path) -> Path:
    """`FILE.npz` → `FILE.manifest.json` (as the CLI names it)."""
    return npz.with_suffix(".manifest.json")


def load(path: str | Path) -> Candidates:
    path = Path(path)
    mpath = manifest_path(path)
    if not mpath.exists():
        raise ValueError(f"{path}: no manifest {mpath.name} beside it")
    manifest = json.loads(mpath.read_text())
    version = manifest.get("features_version")
    if version != FEATURES_VERSION:
        raise ValueError(f"{mpath}: features_version {version}, this pipeline reads {FEATURES_VERSION}")
    names = input_names(manifest, mpath)
    z = np.load(path)
    missing = [k for k in ("x", "gain", "gain_seeds", "mission", "episode", "step") if k not in z.files]
    if missing:
        raise ValueError(f"{path}: no array {', '.join(missing)}")
    x = z["x"].astype(np.float32)
    n = len(x)
    if x.ndim != 2 or x.shape[1] != GATE_INPUTS:
        raise ValueError(f"{path}: x is {x.shape}, expected [N, {GATE_INPUTS}]")
    gain = z["gain"].astype(np.float32)
    seeds = z["gain_seeds"].astype(np.float32)
    if seeds.ndim == 1:
        seeds = seeds[:, None]
    for k, a in (("gain", gain), ("gain_seeds", seeds), ("mission", z["mission"]),
                 ("episode", z["episode"]), ("step", z["step"])):
        if len(a) != n:
            raise ValueError(f"{path}: {k} has {len(a)} rows, x has {n}")
    if not (np.isfinite(x).all() and np.isfinite(gain).all() and np.isfinite(seeds).all()):
        raise ValueError(f"{path}: x, gain or gain_seeds holds a NaN or an infinity")
    onehots = x[:, N_FEATURES:]
    for lo, hi, what in ((0, N_TYPES, "type"), (N_TYPES, N_TYPES + N_ROLES, "role")):
        block = onehots[:, lo:hi]
        bad = ~((block == 0) | (block == 1)).all(axis=1) | (block.sum(axis=1) != 1)
        if bad.any():
            raise ValueError(f"{path}: row {int(np.flatnonzero(bad)[0])}: the {what} one-hot is not one-hot")
    if n and not np.allclose(seeds.mean(axis=1), gain, atol=1e-3 * max(1.0, float(np.abs(gain).max()))):
        raise ValueError(f"{path}: gain is not the mean of gain_seeds")
    missions = manifest.get("missions", [])
    mission = z["mission"].astype(np.int32)
    if n and missions and (mission.min() < 0 or mission.max() >= len(missions)):
        raise ValueError(f"{path}: mission index {int(mission.max())} is outside the manifest's "
                         f"{len(missions)} missions")
    return Candidates(x, gain, seeds, mission, z["episode"].astype(np.int32), z["step"].astype(np.int32),
                      manifest, names, str(path))


def split_by_episode(c: Candidates, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the training and validation candidates: a seeded share of the
    (mission, episode) pairs is held out whole, so candidates of one episode
    (which share its history) are never on both sides."""
    keys = c.episode_keys()
    episodes = np.unique(keys)
    if len(episodes) < 2:
        raise ValueError(f"{c.path}: {len(episodes)} episode(s); a split by episode needs at least 2")
    n_val = min(len(episodes) - 1, max(1, round(val_fraction * len(episodes))))
    held = np.random.default_rng(seed).permutation(episodes)[:n_val]
    is_val = np.isin(keys, held)
    return np.flatnonzero(~is_val), np.flatnonzero(is_val)


def _mission_name(m) -> str:
    if isinstance(m, dict):
        return str(m.get("name") or m.get("mission") or m)
    return str(m)


def summary(c: Candidates) -> dict:
    """What the model card says of its training data: the manifest's scalar
    fields, the mission names and the counts."""
    out = {k: v for k, v in c.manifest.items() if isinstance(v, (str, int, float, bool)) or v is None}
    names = [_mission_name(m) for m in c.manifest.get("missions", [])]
    out.update({
        "file": Path(c.path).name,
        "candidates": len(c),
        "episodes": int(len(np.unique(c.episode_keys()))),
        "continuation_seeds": int(c.gain_seeds.shape[1]),
        "missions": names,
        "candidates_per_type": {t: int((c.types() == i).sum()) for i, t in enumerate(c.type_names)},
    })
    return out
