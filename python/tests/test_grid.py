"""`usar.GridEnv`: the PettingZoo API, determinism, and equality with the Rust simulator."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test, seed_test
from pettingzoo.utils.conversions import parallel_to_aec

import usar

SMALL = dict(region="top-left", planning=False, mission_steps=200)


def test_parallel_api():
    parallel_api_test(usar.GridEnv(**SMALL), num_cycles=300)


def test_parallel_api_full_map_with_planning():
    parallel_api_test(usar.GridEnv(region="full", mission_steps=20), num_cycles=600)


def test_parallel_seed():
    parallel_seed_test(lambda: usar.GridEnv(randomization="all", **SMALL), num_cycles=200)


def test_aec_seed():
    seed_test(lambda: parallel_to_aec(usar.GridEnv(randomization="victims", **SMALL)), num_cycles=200)


def test_agents_spaces_and_masks():
    env = usar.GridEnv(region="full")
    assert env.possible_agents == ["medic", "engineer", "transporter"]
    obs, infos = env.reset(seed=3)
    rows, cols = env.shape
    for a in env.agents:
        o = obs[a]
        assert o["observation"].shape == (rows, cols, 6) and o["observation"].dtype == np.uint8
        assert env.observation_space(a).contains(o)
        # Planning: nobody moves.
        assert o["action_mask"].tolist() == [1] + [0] * 9
        assert infos[a]["seed"] == 3 and infos[a]["phase"] == "planning"
    env2 = usar.GridEnv(planning=False, allow_swap=True, roles=["medic", "medic", "engineer"])
    assert env2.possible_agents == ["medic_0", "medic_1", "engineer"]
    obs, _ = env2.reset(seed=0)
    assert obs["medic_0"]["action_mask"].tolist() == [1] * 8 + [1, 0]


def test_rewards_and_hashes_equal_the_rust_simulator():
    rng = np.random.default_rng(5)
    env = usar.GridEnv(randomization="victims", **SMALL)
    env.reset(seed=42)
    actions = rng.integers(0, 8, size=(200, 3))
    hashes, rewards, scores = [], [], []
    for t in range(200):
        _, rew, _, trunc, infos = env.step(dict(zip(env.possible_agents, actions[t].tolist())))
        hashes.append(env.state_hash())
        rewards.append([rew[a] for a in env.possible_agents])
        scores.append(infos["medic"]["score"])
    assert all(trunc.values()) and env.agents == []
    h, r, s = usar.GridEnv.trace(env.config, 42, actions)
    assert h.tolist() == hashes
    np.testing.assert_array_equal(r, np.array(rewards, dtype=np.float32))
    assert s.tolist() == scores


def test_replays_a_cli_session_log(generated):
    """The log `usar generate` wrote, replayed through the PettingZoo API:
    the same score every step and the final state hash the log records."""
    log = usar.read_log(generated["log0"])
    start, stop, steps = log.start(), log.stop(), log.steps()
    assert not steps["markers"].any()
    env = usar.GridEnv(config=start["config"])
    env.reset(seed=start["seeds"]["parent"])
    for t, acts in enumerate(steps["actions"].tolist()):
        _, _, _, _, infos = env.step(dict(zip(env.possible_agents, acts)))
        assert infos["medic"]["score"] == steps["score"][t], f"step {t + 1}"
    assert env.agents == []
    assert f"{env.state_hash():016x}" == stop["state_hash"]


def test_unseeded_resets_are_reproducible_from_the_reported_seed():
    env = usar.GridEnv(randomization="all", **SMALL)
    _, infos = env.reset()
    seed = infos["medic"]["seed"]
    # Drawn as every producer draws seeds: below 2^53, so JSON readers keep it exact.
    assert 0 <= seed < 1 << 53
    h0 = env.state_hash()
    _, infos2 = env.reset()
    assert infos2["medic"]["seed"] == usar.child_seed(seed, 1)
    env.reset(seed=seed)
    assert env.state_hash() == h0


def test_render_rgb():
    env = usar.GridEnv(render_mode="rgb_array", render_scale=4, **SMALL)
    env.reset(seed=1)
    img = env.render()
    rows, cols = env.shape
    assert img.shape == (rows * 4, cols * 4, 3) and img.dtype == np.uint8
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 4
    assert env.state().shape == (rows, cols, 6)


def test_out_of_range_action_raises():
    env = usar.GridEnv(**SMALL)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="out of range"):
        env.step({"medic": 12})
