"""The USAR team simulator for Python: both simulators of the Rust core
(``usar-core``) as PettingZoo environments, the graph simulator batched, and
readers for session logs and ``usar features`` files.

Everything that decides what happens is in the Rust core; this package only
converts configs, moves buffers into numpy arrays and speaks PettingZoo.
"""

from ._usar import (
    FEATURE_NAMES,
    FEATURES_VERSION,
    ConfigError,
    LogError,
    child_seed,
)
from .config import graph_config, grid_config
from .graph import GraphEnv
from .grid import GridEnv
from .logs import FeatureSet, SessionLog, read_features, read_log
from .vector import VecGraphEnv, masked_random_actions

__all__ = [
    "FEATURE_NAMES",
    "FEATURES_VERSION",
    "ConfigError",
    "FeatureSet",
    "GraphEnv",
    "GridEnv",
    "LogError",
    "SessionLog",
    "VecGraphEnv",
    "child_seed",
    "graph_config",
    "grid_config",
    "masked_random_actions",
    "read_features",
    "read_log",
]
