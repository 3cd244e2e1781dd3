"""``GridEnv``: the grid simulator (``usar_core::grid::GridSim``) as a PettingZoo ``ParallelEnv``."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from gymnasium import spaces

from . import _usar
from .config import merge
from .core_env import CoreEnv

ACTION_NAMES: list[str] = _usar.GridCore.action_names()
"""Grid action names by index (``usar_core::grid::Action::ALL``)."""


class GridEnv(CoreEnv):
    """The three-agent grid mission on 1 m cells at 4 Hz.

    Agents are named by role (``medic``, ``engineer``, ``transporter``). Each
    agent observes ``{"observation": uint8 (ROW, COL, 6), "action_mask": int8
    (A,)}``: the dense observation of ``usar_core::grid::DenseObs`` (channel
    layout in ``crate/src/grid/obs.rs``: object, state, agent, heading,
    carried, marker) and which of the A = 10 actions (``ACTION_NAMES``) the
    phase and the config allow (only ``still`` during planning; ``swap`` and
    ``forced_drop`` when the config enables them). Other actions that do
    nothing where the agent stands are refused by the simulator, as in Rust.
    Rewards are each agent's own (``StepOutcome.rewards``); the episode ends
    by time, reported as truncation. ``state()`` is the true (ROW, COL, 6)
    state; ``render()`` an RGB picture of it.

    Config fields are ``GridConfig``'s (``crate/src/grid/config.rs``), given
    as keyword arguments or a ``config`` dict: e.g. ``planning=False,
    mission_steps=600, randomization="victims", features={"markers": False}``.
    """

    metadata = {
        "name": "usar_grid_v0",
        "render_modes": ["rgb_array"],
        "render_fps": 4,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        mission: str = "saturn-a",
        region: str = "full",
        render_mode: str | None = None,
        config: dict[str, Any] | None = None,
        render_scale: int = 8,
        **kwargs: Any,
    ) -> None:
        cfg = merge({"mission": mission, "region": region}, config, kwargs)
        self._bind(lambda c: _usar.GridCore(c, 0), cfg, render_mode, render_scale)
        rows, cols = self._core.shape()
        self.shape = (rows, cols)
        high = np.broadcast_to(_usar.GridCore.channel_max(), (rows, cols, _usar.GRID_CHANNELS)).copy()
        self._high = high
        self._spaces = {
            a: spaces.Dict(
                {
                    "observation": spaces.Box(0, high, dtype=np.uint8),
                    "action_mask": spaces.Box(0, 1, (_usar.GRID_ACTIONS,), dtype=np.int8),
                }
            )
            for a in self.possible_agents
        }
        self._action_spaces = {a: spaces.Discrete(_usar.GRID_ACTIONS) for a in self.possible_agents}
        self.state_space = spaces.Box(0, high, dtype=np.uint8)

    def observation_space(self, agent: str) -> spaces.Space:
        return self._spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self._action_spaces[agent]

    def _obs(self, obs: np.ndarray, masks: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
        return {
            a: {"observation": obs[i], "action_mask": masks[i]}
            for i, a in enumerate(self.possible_agents)
            if a in self.agents
        }

    def reset(self, seed: int | None = None, options: dict | None = None):
        self.episode_seed = self._seeds.next(seed)
        self._core.reset(self.episode_seed)
        self.agents = list(self.possible_agents)
        obs = self._obs(self._core.observe(), self._core.masks())
        info = {"seed": self.episode_seed, "score": 0, "phase": self._core.phase()}
        return obs, {a: dict(info) for a in self.agents}

    def step(self, actions: dict[str, int]):
        if not self.agents:
            raise RuntimeError("the episode is over: call reset()")
        names = self.possible_agents
        get = actions.get
        rewards, score, done, obs, masks = self._core.step_observe([int(get(a, 0)) for a in names])
        # Every agent is live until the episode ends (by time, for all at once).
        observations = {
            a: {"observation": o, "action_mask": m} for a, o, m in zip(names, obs, masks)
        }
        rew = dict(zip(names, rewards))
        terminations = dict.fromkeys(names, False)
        truncations = dict.fromkeys(names, done)
        infos = {a: {"score": score} for a in names}
        if done:
            self.agents = []
        return observations, rew, terminations, truncations, infos

    # Access to the simulator beyond PettingZoo, for evaluation and tests.

    @property
    def score(self) -> int:
        return self._core.score()

    @property
    def phase(self) -> str:
        return self._core.phase()

    def events(self) -> list[dict]:
        """The last step's simulator events (``usar_core::grid::Event``)."""
        return self._core.events()

    def agent_poses(self) -> list[tuple[int, int, int, int]]:
        """Each agent's (row, col, heading 0 N .. 3 W, carried victim index or -1)."""
        return self._core.agents()

    @staticmethod
    def trace(config: dict[str, Any], seed: int, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The Rust simulator stepping ``actions`` (T, 3) from ``seed`` in one loop:
        (state hash, rewards (T, 3), score) after each step."""
        return _usar.GridCore.trace(config, seed, np.asarray(actions, dtype=np.uint8).tolist())
