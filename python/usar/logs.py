"""Readers for session logs (``docs/session-log.md``) and ``usar features`` files."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import _usar

SessionLog = _usar.SessionLog
"""A parsed session log (``usar_core::log``): ``start()``, ``stop()``,
``messages()``, ``steps()`` (numpy arrays), ``events()``, ``chats()``,
``replay()`` (re-simulated and checked, as ``usar replay``) and
``features(every)`` (``usar_core::features::from_log``)."""


def read_log(path: str | os.PathLike) -> SessionLog:
    """Reads and parses a session log file; a bad line raises :class:`usar.LogError` naming it."""
    text = Path(path).read_text(encoding="utf-8")
    try:
        return SessionLog(text)
    except _usar.LogError as e:
        raise _usar.LogError(f"{path}: {e}") from None


@dataclass
class FeatureSet:
    """An ``usar features`` / ``usar generate --features`` file.

    Rows of every mission are concatenated: ``features`` float32 (R, 18)
    (columns ``names``), ``step`` int32 (R,), ``m1``, ``m1_ahead`` float32
    (R,); mission m is rows ``offsets[m]:offsets[m + 1]``, its final score
    ``m1_final[m]``. ``manifest`` is the file's manifest (logs, seeds,
    layout version).
    """

    features: np.ndarray
    step: np.ndarray
    m1: np.ndarray
    m1_ahead: np.ndarray
    offsets: np.ndarray
    m1_final: np.ndarray
    names: list[str]
    manifest: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.offsets) - 1

    def mission(self, m: int) -> dict[str, np.ndarray]:
        """Mission m's rows (views)."""
        if not 0 <= m < len(self):
            raise IndexError(f"mission {m} out of range (0..{len(self)})")
        s = slice(int(self.offsets[m]), int(self.offsets[m + 1]))
        return {
            "features": self.features[s],
            "step": self.step[s],
            "m1": self.m1[s],
            "m1_ahead": self.m1_ahead[s],
            "m1_final": float(self.m1_final[m]),
        }


def read_features(path: str | os.PathLike) -> FeatureSet:
    """Reads an ``.npz`` written by ``usar features`` with its manifest
    (``FILE.manifest.json``), checking the layout version and the feature
    names against this build's core (``usar_core::features``)."""
    path = Path(path)
    manifest_path = path.with_suffix(".manifest.json")
    manifest: dict[str, Any] = {}
    if manifest_path.exists():
        manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        version = manifest.get("features_version")
        if version != _usar.FEATURES_VERSION:
            raise ValueError(
                f"{manifest_path}: features_version {version}, this build reads {_usar.FEATURES_VERSION}"
            )
        if list(manifest.get("feature_names", [])) != list(_usar.FEATURE_NAMES):
            raise ValueError(f"{manifest_path}: feature_names differ from this build's")
    with np.load(path) as z:
        missing = {"features", "step", "m1", "m1_ahead", "offsets", "m1_final"} - set(z.files)
        if missing:
            raise ValueError(f"{path}: not an usar features file (missing {sorted(missing)})")
        fs = FeatureSet(
            features=z["features"],
            step=z["step"],
            m1=z["m1"],
            m1_ahead=z["m1_ahead"],
            offsets=z["offsets"],
            m1_final=z["m1_final"],
            names=list(_usar.FEATURE_NAMES),
            manifest=manifest,
        )
    if fs.features.ndim != 2 or fs.features.shape[1] != len(_usar.FEATURE_NAMES):
        raise ValueError(f"{path}: features has shape {fs.features.shape}, expected (R, {len(_usar.FEATURE_NAMES)})")
    if fs.offsets[-1] != len(fs.features):
        raise ValueError(f"{path}: offsets end at {fs.offsets[-1]}, rows are {len(fs.features)}")
    return fs
