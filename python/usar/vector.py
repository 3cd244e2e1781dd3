"""``VecGraphEnv``: many graph environments stepped in one call (``usar_core::graph::VecEnv``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _usar
from .config import merge


class VecGraphEnv:
    """E graph environments on one map, stepped together.

    ``step(actions)`` takes uint32 (E, N) and returns ``(obs, rewards, dones,
    masks)``: ``obs`` a dict of ``graph`` float32 (E, N, G, 14), ``agent``
    (E, N, 6), ``agent_id`` (E, N, N) (and ``state_graph``, ``state_agent``
    with ``state=True``), ``rewards`` float32 (E,) (the team reward),
    ``dones`` uint8 (E,), ``masks`` uint8 (E, N, A). Each agent's reward is in
    ``agent_rewards`` float32 (E, N), as the config's ``agent_rewards`` says
    (``"own"``, the default: the agent that acted earns each event's reward;
    ``"shared"``: the team reward for everyone). These arrays are owned by
    the batch and overwritten in place by the next step (one copy from the
    simulator's buffers per call, none per agent): copy what you keep.

    With ``auto_reset`` an environment whose episode ended starts its next
    one at once (the arrays then hold its first observation). Environment
    i's k-th episode has parent seed ``child_seed(child_seed(seed, i), k)``,
    so a batch equals :class:`usar.GraphEnv` instances reset with those
    seeds. An action a mask forbids raises ``ValueError`` naming the
    environment and the agent, and nothing changes.
    """

    def __init__(
        self,
        n_envs: int = 64,
        region: str = "left",
        mission: str = "saturn-a",
        seed: int = 0,
        auto_reset: bool = True,
        observations: bool = True,
        state: bool = False,
        config: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        cfg = merge({"mission": mission, "region": region}, config, kwargs)
        self._v = _usar.VecGraph(cfg, n_envs, seed, auto_reset, observations, state)
        self.config: dict[str, Any] = self._v.config()
        self.n_envs: int = self._v.n_envs
        self.n_agents: int = self._v.n_agents
        self.n_actions: int = self._v.n_actions
        self.n_nodes: int = self._v.n_nodes
        self.still = self.n_nodes + _usar.GRAPH_ACT_STILL
        self.obs: dict[str, np.ndarray] = {}
        if observations:
            self.obs.update(graph=self._v.obs_graph, agent=self._v.obs_agent, agent_id=self._v.agent_ids)
        if state:
            self.obs.update(state_graph=self._v.state_graph, state_agent=self._v.state_agent)
        self.rewards: np.ndarray = self._v.rewards
        self.agent_rewards: np.ndarray = self._v.agent_rewards
        self.dones: np.ndarray = self._v.dones
        self.masks: np.ndarray = self._v.masks

    def step(self, actions) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
        a = np.ascontiguousarray(actions, dtype=np.uint32)
        self._v.step(a)
        return self.obs, self.rewards, self.dones, self.masks

    def reset(self) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """Starts every environment's next episode."""
        self._v.reset_all()
        return self.obs, self.masks

    def reset_env(self, i: int) -> None:
        self._v.reset_env(i)

    def state_hashes(self) -> np.ndarray:
        """``GraphEnv::state_hash`` of each environment, uint64 (E,)."""
        return self._v.state_hashes()

    def finished(self, i: int) -> dict | None:
        """Stats (``EpisodeStats``) of environment i's last finished episode."""
        return self._v.finished(i)


def masked_random_actions(masks: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One uniformly random valid action per agent: masks (..., A) -> uint32 (...)."""
    u = rng.random(masks.shape, dtype=np.float32)
    u *= masks
    return u.argmax(axis=-1).astype(np.uint32)
