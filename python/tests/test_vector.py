"""`usar.VecGraphEnv`: the batch equals stepping environments one by one."""

import numpy as np
import pytest

import usar


@pytest.mark.parametrize("agent_rewards", ["own", "shared"])
def test_batch_equals_single_environments(agent_rewards):
    e, seed = 5, 7
    cfg = {"max_steps": 25, "agent_rewards": agent_rewards}
    v = usar.VecGraphEnv(n_envs=e, region="left", seed=seed, state=True, config=cfg)
    singles = [usar.GraphEnv(region="left", config=cfg) for _ in range(e)]
    obs = [s.reset(seed=usar.child_seed(usar.child_seed(seed, i), 0))[0] for i, s in enumerate(singles)]
    episode = [0] * e
    rng = np.random.default_rng(3)
    n, g = v.n_agents, v.n_nodes
    finished = 0
    earned = np.zeros(n, dtype=int)
    for _ in range(120):
        acts = usar.masked_random_actions(v.masks, rng)
        vobs, rewards, dones, masks = v.step(acts)
        for i, s in enumerate(singles):
            o, rew, term, trunc, info = s.step(dict(zip(s.possible_agents, acts[i].tolist())))
            assert rewards[i] == info["engineer"]["team_reward"]
            assert v.agent_rewards[i].tolist() == [rew[a] for a in s.possible_agents]
            earned += v.agent_rewards[i] != 0
            done = term["engineer"] or trunc["engineer"]
            assert bool(dones[i]) == done
            if done:
                finished += 1
                assert v.finished(i) == s.stats()
                episode[i] += 1
                o, _ = s.reset(seed=usar.child_seed(usar.child_seed(seed, i), episode[i]))
            assert v.state_hashes()[i] == s.state_hash()
            for k, a in enumerate(s.possible_agents):
                flat = o[a]["observation"]
                np.testing.assert_array_equal(vobs["graph"][i, k].reshape(-1), flat[: g * 14])
                np.testing.assert_array_equal(vobs["agent"][i, k], flat[g * 14 : g * 14 + 6])
                np.testing.assert_array_equal(vobs["agent_id"][i, k], flat[g * 14 + 6 :])
                np.testing.assert_array_equal(masks[i, k], o[a]["action_mask"])
            state = np.concatenate([vobs["state_graph"][i].reshape(-1), vobs["state_agent"][i].reshape(-1)])
            np.testing.assert_array_equal(state, s.state())
    assert finished >= e
    assert (earned > 0).all()


def test_buffers_are_overwritten_in_place():
    v = usar.VecGraphEnv(n_envs=3, region="middle")
    graph = v.obs["graph"]
    obs, rewards, dones, masks = v.step(np.full((3, v.n_agents), v.still))
    assert obs["graph"] is graph and masks is v.masks
    assert masks.dtype == np.uint8 and masks.shape == (3, v.n_agents, v.n_actions)
    assert v.agent_rewards.dtype == np.float32 and v.agent_rewards.shape == (3, v.n_agents)
    agent_rewards = v.agent_rewards
    v.step(np.full((3, v.n_agents), v.still))
    assert v.agent_rewards is agent_rewards


def test_invalid_action_rejects_the_batch():
    v = usar.VecGraphEnv(n_envs=4, region="left", seed=1)
    before = v.state_hashes().copy()
    acts = np.full((4, v.n_agents), v.still, dtype=np.uint32)
    acts[2, 1] = int(np.flatnonzero(v.masks[2, 1] == 0)[0])
    with pytest.raises(ValueError, match="environment 2: agent 1"):
        v.step(acts)
    np.testing.assert_array_equal(v.state_hashes(), before)
    with pytest.raises(ValueError, match="expected 12 actions"):
        v.step(np.zeros(5, dtype=np.uint32))
