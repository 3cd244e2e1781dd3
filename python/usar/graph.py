"""``GraphEnv``: the room-graph simulator (``usar_core::graph::GraphEnv``) as a PettingZoo ``ParallelEnv``."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from . import _usar
from .config import merge
from .core_env import CoreEnv


class GraphEnv(CoreEnv):
    """The team on the room graph of a region (the thesis's macromanagement environment).

    Agents are named by role (default team: ``engineer``, ``medic``,
    ``transporter``). Each agent observes ``{"observation": float32 (D,),
    "action_mask": int8 (A,)}`` with D = G × 14 + 6 + N: its rows of the
    core's ``graph`` buffer (G nodes × 13 node features + "I am here"), its
    ``agent`` row (carried type, role) and its one-hot index; A = G + 5
    (move to node j, clean, stabilize, pick, evacuate, still; see
    ``docs/graph.md``). ``state()`` is ``state_graph`` then ``state_agent``.

    The simulator rejects an action its mask forbids. With
    ``invalid_action="still"`` (the default, so that unmasked samplers work)
    such an action is replaced by ``still`` and the agent's info says
    ``invalid_action: True``; with ``"raise"`` it raises ``ValueError``.

    Rewards: each agent's own reward, as the config's ``agent_rewards`` says
    (``"own"``, the default: each event's reward goes to the agent that acted,
    e.g. an evacuation's to its carrier, and the agents' rewards sum to the
    team reward; ``"shared"``: every agent receives the team reward). The team
    reward is in every agent's ``infos[agent]["team_reward"]``. Config fields: ``mission``,
    ``region``, ``build`` (``BuildOptions``) and ``EnvConfig``'s
    (``crate/src/graph/env.rs``: roles, max_steps, randomize, rewards, ...).
    """

    metadata = {
        "name": "usar_graph_v0",
        "render_modes": ["rgb_array"],
        "render_fps": 2,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        region: str = "left",
        mission: str = "saturn-a",
        render_mode: str | None = None,
        config: dict[str, Any] | None = None,
        invalid_action: str = "still",
        render_scale: int = 6,
        **kwargs: Any,
    ) -> None:
        if invalid_action not in ("still", "raise"):
            raise ValueError("invalid_action must be 'still' or 'raise'")
        cfg = merge({"mission": mission, "region": region}, config, kwargs)
        self._bind(lambda c: _usar.GraphCore(c, 0), cfg, render_mode, render_scale)
        self.invalid_action = invalid_action
        self.n_nodes = self._core.n_nodes()
        self.n_actions = self._core.n_actions()
        self.still = self.n_nodes + _usar.GRAPH_ACT_STILL
        self.node_ids: list[str] = self._core.node_ids()
        d = self._core.obs_len()
        self._spaces = {
            a: spaces.Dict(
                {
                    "observation": spaces.Box(0.0, 1.0, (d,), dtype=np.float32),
                    "action_mask": spaces.Box(0, 1, (self.n_actions,), dtype=np.int8),
                }
            )
            for a in self.possible_agents
        }
        self._action_spaces = {a: spaces.Discrete(self.n_actions) for a in self.possible_agents}
        self.state_space = spaces.Box(0.0, 1.0, (self._core.state_len(),), dtype=np.float32)

    def observation_space(self, agent: str) -> spaces.Space:
        return self._spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self._action_spaces[agent]

    def _obs(self) -> dict[str, dict[str, np.ndarray]]:
        obs, masks = self._core.observe()
        return {
            a: {"observation": obs[i], "action_mask": masks[i]}
            for i, a in enumerate(self.possible_agents)
            if a in self.agents
        }

    def reset(self, seed: int | None = None, options: dict | None = None):
        self.episode_seed = self._seeds.next(seed)
        self._core.reset(self.episode_seed)
        self.agents = list(self.possible_agents)
        return self._obs(), {a: {"seed": self.episode_seed} for a in self.agents}

    def step(self, actions: dict[str, int]):
        if not self.agents:
            raise RuntimeError("the episode is over: call reset()")
        acts = [int(actions.get(a, self.still)) for a in self.possible_agents]
        team, agent_rewards, terminated, truncated, replaced = self._core.step(acts, self.invalid_action == "still")
        live = self.agents
        observations = self._obs()
        rewards = {a: agent_rewards[i] for i, a in enumerate(self.possible_agents) if a in live}
        terminations = dict.fromkeys(live, terminated)
        truncations = dict.fromkeys(live, truncated)
        infos = {
            a: {"invalid_action": replaced[i], "team_reward": team}
            for i, a in enumerate(self.possible_agents)
            if a in live
        }
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    # Access to the simulator beyond PettingZoo, for evaluation and tests.

    def stats(self) -> dict:
        """The episode's counters (``EpisodeStats``: m1, rewards, evacuations, ...)."""
        return self._core.stats()

    def episode_agent_rewards(self) -> dict[str, float]:
        """Each agent's rewards summed over the episode so far (per ``agent_rewards``)."""
        return dict(zip(self.possible_agents, self._core.episode_agent_rewards()))

    def events(self) -> list[dict]:
        return self._core.events()

    def agent_nodes(self) -> list[int]:
        return self._core.agent_nodes()

    @staticmethod
    def trace(config: dict[str, Any], seed: int, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The Rust environment stepping ``actions`` (T, N) from ``seed`` in one
        loop (episode k after the first from ``child_seed(seed, k)``): (state
        hash (T,), team reward (T,), each agent's reward (T, N), done (T,))
        after each step."""
        return _usar.GraphCore.trace(config, seed, np.asarray(actions, dtype=np.uint32).tolist())
