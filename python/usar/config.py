"""Configs: plain dicts checked and completed by the Rust core.

The fields are the Rust configs' (``usar_core::grid::GridConfig`` and
``usar_core::graph::EnvConfig``, plus ``mission``, ``region`` and ``build``
for the graph), so a field added there is accepted here unchanged. A bad
value raises :class:`usar.ConfigError` whose ``field`` names it.
"""

from __future__ import annotations

import secrets
from typing import Any

from . import _usar


def merge(base: dict[str, Any], config: dict[str, Any] | None, kwargs: dict[str, Any]) -> dict[str, Any]:
    """``base`` (the constructor's named arguments), then ``config``, then keyword arguments."""
    out = dict(base)
    if config is not None:
        if not isinstance(config, dict):
            raise _usar.ConfigError(f"config must be a dict, got {type(config).__name__}")
        out.update(config)
    out.update(kwargs)
    return out


def grid_config(config: dict[str, Any] | None = None, **kwargs: Any) -> dict[str, Any]:
    """The complete grid config (every default filled in) for the given fields."""
    return _usar.grid_config_dict(merge({}, config, kwargs))


def graph_config(config: dict[str, Any] | None = None, **kwargs: Any) -> dict[str, Any]:
    """The complete graph config (mission, region, build options, ``EnvConfig``)."""
    return _usar.graph_config_dict(merge({}, config, kwargs))


def agent_names(roles: list[str]) -> list[str]:
    """Agents are named by role; a role held by more than one agent gets ``_k`` suffixes."""
    if len(set(roles)) == len(roles):
        return list(roles)
    seen: dict[str, int] = {}
    out = []
    for r in roles:
        if roles.count(r) == 1:
            out.append(r)
        else:
            out.append(f"{r}_{seen.get(r, 0)}")
            seen[r] = seen.get(r, 0) + 1
    return out


class EpisodeSeeds:
    """Parent seeds of successive episodes, as the Rust side derives them.

    ``reset(seed=s)`` plays episode seed ``s``; each later ``reset()`` without
    a seed plays ``child_seed(s, k)`` for its k-th episode. With no seed ever
    given, ``s`` is drawn from the operating system's entropy (and reported in
    the infos as ``seed``, so the episode can be reproduced).
    """

    def __init__(self) -> None:
        self.base: int | None = None
        self.k = 0

    def next(self, seed: int | None) -> int:
        if seed is not None:
            self.base, self.k = int(seed) % (1 << 64), 0
            return self.base
        if self.base is None:
            self.base, self.k = _usar.parent_from_entropy(secrets.token_bytes(8)), 0
            return self.base
        self.k += 1
        return _usar.child_seed(self.base, self.k)
