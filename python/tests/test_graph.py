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


def run_masked_random(env, seed, steps, rng):
    """Steps a masked random team; returns the applied actions, hashes, rewards, dones."""
    obs, _ = env.reset(seed=seed)
    acts, hashes, rewards, dones = [], [], [], []
    for _ in range(steps):
        joint = {a: int(env.action_space(a).sample(obs[a]["action_mask"])) for a in env.agents}
        acts.append([joint[a] for a in env.possible_agents])
        obs, rew, term, trunc, _ = env.step(joint)
        hashes.append(env.state_hash())
        rewards.append(rew[env.possible_agents[0]])
        done = term[env.possible_agents[0]] or trunc[env.possible_agents[0]]
        dones.append(done)
        if done:
            obs, _ = env.reset()
    return acts, hashes, rewards, dones


@pytest.mark.parametrize("region", ["left", "middle", "right"])
def test_equals_the_rust_environment(region):
    env = usar.GraphEnv(region=region, max_steps=120)
    for a in env.possible_agents:
        env.action_space(a).seed(9)
    acts, hashes, rewards, dones = run_masked_random(env, 1234, 400, None)
    assert sum(dones) >= 3  # several episodes, each next one from child_seed(1234, k)
    h, r, d = usar.GraphEnv.trace(env.config, 1234, acts)
    assert h.tolist() == hashes
    np.testing.assert_array_equal(r, np.array(rewards, dtype=np.float32))
    assert d.tolist() == dones
    assert sum(rewards) > 0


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
