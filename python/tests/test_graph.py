"""`usar.GraphEnv`: the PettingZoo API, determinism, and equality with the Rust environment."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test, seed_test
from pettingzoo.utils.conversions import parallel_to_aec

import usar


def test_parallel_api():
    parallel_api_test(usar.GraphEnv(region="left", max_steps=150), num_cycles=400)


def test_parallel_api_full_region():
    parallel_api_test(usar.GraphEnv(region="full", max_steps=60), num_cycles=100)


def test_parallel_seed():
    parallel_seed_test(lambda: usar.GraphEnv(region="middle", max_steps=100), num_cycles=150)


def test_aec_seed():
    seed_test(lambda: parallel_to_aec(usar.GraphEnv(region="right", max_steps=100)), num_cycles=150)


def test_spaces():
    env = usar.GraphEnv(region="left")
    assert env.possible_agents == ["engineer", "medic", "transporter"]
    obs, _ = env.reset(seed=2)
    g = env.n_nodes
    for i, a in enumerate(env.agents):
        o = obs[a]["observation"]
        assert o.shape == (g * 14 + 6 + 3,)
        assert env.observation_space(a).contains(obs[a])
        # "I am here" is set on exactly the agent's node; the one-hot index is last.
        here = o[: g * 14].reshape(g, 14)[:, 13]
        assert here.sum() == 1 and here[env.agent_nodes()[i]] == 1
        assert o[-3:].tolist() == [float(k == i) for k in range(3)]
        assert obs[a]["action_mask"][env.still] == 1
    assert env.state().shape == env.state_space.shape


def run_masked_random(env, seed, steps):
    """Steps a masked random team; returns the applied actions, hashes, team
    rewards, each agent's rewards (T, N) and dones, checking each episode's
    summed agent rewards as it ends."""
    obs, _ = env.reset(seed=seed)
    acts, hashes, team, agent_rewards, dones = [], [], [], [], []
    episode = np.zeros(len(env.possible_agents))
    for _ in range(steps):
        joint = {a: int(env.action_space(a).sample(obs[a]["action_mask"])) for a in env.agents}
        acts.append([joint[a] for a in env.possible_agents])
        obs, rew, term, trunc, infos = env.step(joint)
        hashes.append(env.state_hash())
        assert list(rew) == env.possible_agents
        agent_rewards.append([rew[a] for a in env.possible_agents])
        team.append(infos[env.possible_agents[0]]["team_reward"])
        assert all(i["team_reward"] == team[-1] for i in infos.values())
        episode += agent_rewards[-1]
        np.testing.assert_allclose(list(env.episode_agent_rewards().values()), episode, rtol=1e-6)
        done = term[env.possible_agents[0]] or trunc[env.possible_agents[0]]
        dones.append(done)
        if done:
            obs, _ = env.reset()
            episode[:] = 0
            assert list(env.episode_agent_rewards().values()) == [0.0] * len(episode)
    return acts, hashes, team, np.array(agent_rewards, dtype=np.float32), dones


@pytest.mark.parametrize("agent_rewards", ["own", "shared"])
@pytest.mark.parametrize("region", ["left", "middle", "right"])
def test_equals_the_rust_environment(region, agent_rewards):
    env = usar.GraphEnv(region=region, max_steps=120, agent_rewards=agent_rewards)
    for a in env.possible_agents:
        env.action_space(a).seed(9)
    acts, hashes, team, per_agent, dones = run_masked_random(env, 1234, 400)
    assert sum(dones) >= 3  # several episodes, each next one from child_seed(1234, k)
    h, r, ar, d = usar.GraphEnv.trace(env.config, 1234, acts)
    assert h.tolist() == hashes
    np.testing.assert_array_equal(r, np.array(team, dtype=np.float32))
    np.testing.assert_array_equal(ar, per_agent)
    assert d.tolist() == dones
    assert sum(team) > 0
    if agent_rewards == "shared":
        np.testing.assert_array_equal(per_agent, np.repeat(r[:, None], 3, axis=1))
    else:
        np.testing.assert_allclose(per_agent.sum(axis=1), r, rtol=1e-6)
        assert (per_agent > 0).sum(axis=0).min() > 0  # every agent earned something of its own
        assert ((per_agent > 0).sum(axis=1) < 3).any()  # and not always all of them


def test_own_rewards_go_to_the_agent_that_acted():
    """Events name their agent: under `own` each agent's reward is the sum of its events' rewards."""
    env = usar.GraphEnv(region="right", max_steps=300)
    rng = np.random.default_rng(5)
    obs, _ = env.reset(seed=21)
    kinds = set()
    while env.agents:
        joint = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
        obs, rew, _, _, _ = env.step(joint)
        mine = dict.fromkeys(env.possible_agents, 0.0)
        for e in env.events():
            mine[env.possible_agents[e["agent"]]] += e["reward"]
            kinds.add(e["kind"])
        assert rew == pytest.approx(mine)
    assert len(kinds) >= 3


def test_invalid_actions():
    env = usar.GraphEnv(region="left")
    obs, _ = env.reset(seed=0)
    masks = {a: obs[a]["action_mask"] for a in env.agents}
    bad = {a: int(np.flatnonzero(masks[a] == 0)[0]) for a in env.agents}
    before = env.state_hash()
    _, _, _, _, infos = env.step(bad)
    assert all(infos[a]["invalid_action"] for a in env.agents)
    strict = usar.GraphEnv(region="left", invalid_action="raise")
    obs, _ = strict.reset(seed=0)
    assert strict.state_hash() == before
    with pytest.raises(ValueError, match="not available"):
        strict.step(bad)
    assert strict.state_hash() == before


def test_render_rgb():
    env = usar.GraphEnv(region="right", render_mode="rgb_array")
    env.reset(seed=4)
    img = env.render()
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 4
