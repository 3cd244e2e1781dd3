"""What both PettingZoo environments share: a Rust simulator behind the API.

Each environment wraps one core object (``_usar.GridCore`` or
``_usar.GraphCore``) that owns the episode; this class holds the set-up and
the members that only forward to it.
"""

from __future__ import annotations

import warnings
from typing import Any, Callable

from pettingzoo import ParallelEnv

from .config import EpisodeSeeds, agent_names


class CoreEnv(ParallelEnv):
    def _bind(
        self,
        make_core: Callable[[dict[str, Any]], Any],
        cfg: dict[str, Any],
        render_mode: str | None,
        render_scale: int,
    ) -> None:
        """Checks the render mode, builds the core from ``cfg`` (a bad field
        raises ``usar.ConfigError``) and sets the PettingZoo attributes."""
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}")
        self._core = make_core(cfg)
        self.config: dict[str, Any] = self._core.config()
        self.render_mode = render_mode
        self.render_scale = render_scale
        self.possible_agents: list[str] = agent_names(self._core.roles())
        self.agents: list[str] = []
        self._seeds = EpisodeSeeds()
        self.episode_seed: int | None = None

    def state(self):
        return self._core.state()

    def render(self):
        if self.render_mode is None:
            warnings.warn(f"{type(self).__name__}.render() needs render_mode='rgb_array'")
            return None
        return self._core.render(self.render_scale)

    def close(self) -> None:
        pass

    # Access to the simulator beyond PettingZoo, for evaluation and tests.

    def state_hash(self) -> int:
        """The core's ``state_hash`` of the current state (``GridSim`` or ``GraphEnv``)."""
        return self._core.state_hash()
