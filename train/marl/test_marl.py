"""Checks of the learning code without real training (well under 30 s):
``python -m pytest marl/test_marl.py -q`` from train/. Skipped cleanly when
torch, torch-geometric or the ``usar`` package is not installed."""

from __future__ import annotations

import types

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torch_geometric")
usar = pytest.importorskip("usar")

from il.common import CH, COLS, N_ACTIONS, ROWS, GridNet  # noqa: E402
from marl.common import bootstrap_ci, edges_from_masks, observe  # noqa: E402
from marl.model import HIDDEN, GraphActorCritic  # noqa: E402
from marl.train import METHODS, a2c_loss, gae  # noqa: E402

torch.set_num_threads(1)
VARIANTS = [(c, i) for c in ("maxpool", "none", "commnet", "g2anet") for i in ("mask", "onehot")]


@pytest.fixture(scope="module")
def left():
    edges, g = edges_from_masks("left")
    return torch.from_numpy(edges), g


def make(left, comm="maxpool", index="mask", n_actions=None):
    edges, g = left
    return GraphActorCritic(edges, g, 3, n_actions or g + 5, comm=comm, index=index)


def test_edges_match_the_graph_tables(left):
    edges, g = left
    assert g == 28
    assert edges.shape[1] // 2 == 33  # docs/graph.md and the thesis: left has 33 edges


@pytest.mark.parametrize("comm,index", VARIANTS)
def test_forward_shapes_and_masks(left, comm, index):
    torch.manual_seed(0)
    v = usar.VecGraphEnv(n_envs=4, region="left", seed=3)
    net = make(left, comm, index, v.n_actions)
    og, oa, mask, aid = observe(v)
    assert og.shape == (4, 3, 28, 14) and oa.shape == (4, 3, 6) and mask.shape == (4, 3, v.n_actions)
    dist, value, (h, c) = net(og, oa, mask, aid, net.initial_state(4))
    assert dist.probs.shape == (4, 3, v.n_actions)
    assert value.shape == (4, 3)
    assert h.shape == c.shape == (4, 3, HIDDEN)
    # No probability on a masked-out action, and sampled actions step the env.
    assert float(dist.probs[mask == 0].max()) == 0.0
    for _ in range(3):
        a = dist.sample()
        assert bool(mask.gather(-1, a[..., None]).all())
        v.step(a.numpy().astype(np.uint32))
        og, oa, mask, aid = observe(v)
        dist, value, (h, c) = net(og, oa, mask, aid, (h, c))
        assert float(dist.probs[mask == 0].max()) == 0.0
    w_p, w_q = net.attention_by_feature()
    assert w_p.shape == w_q.shape == (14,)


def test_random_masks_are_respected(left):
    torch.manual_seed(1)
    net = make(left)
    b, n, a = 5, 3, 33
    mask = (torch.rand(b, n, a) < 0.2).to(torch.uint8)
    mask[..., 28] = 1  # "still" is always valid
    og = torch.rand(b, n, 28, 14)
    dist, _, _ = net(og, torch.rand(b, n, 6), mask, torch.eye(n).expand(b, n, n), net.initial_state(b))
    assert float(dist.probs[mask == 0].max()) == 0.0
    torch.testing.assert_close(dist.probs.sum(-1), torch.ones(b, n))


def test_maxpool_gives_every_agent_the_union(left):
    net = make(left)
    v = usar.VecGraphEnv(n_envs=1, region="left", seed=5)
    og = observe(v)[0]
    x = net.graph_features(og)
    torch.testing.assert_close(x[0, 0], x[0, 1])
    torch.testing.assert_close(x[0, 0], x[0, 2])
    # Without communication each agent keeps its own view.
    net.comm = "none"
    y = net.graph_features(og)
    assert not torch.allclose(y[0, 0], y[0, 1])


@pytest.mark.parametrize("comm", ["commnet", "g2anet"])
def test_messages_depend_on_the_other_agents(left, comm):
    torch.manual_seed(2)
    net = make(left, comm, "onehot")
    net.eval()
    b = 2
    og, oa = torch.rand(b, 3, 28, 14), torch.rand(b, 3, 6)
    mask, aid = torch.ones(b, 3, 33, dtype=torch.uint8), torch.eye(3).expand(b, 3, 3)
    h = torch.rand(b, 3, HIDDEN)
    torch.manual_seed(3)
    _, v1, _ = net(og, oa, mask, aid, (h, h))
    h2 = h.clone()
    h2[:, 2] += 1.0  # agent 2's memory only
    torch.manual_seed(3)
    _, v2, _ = net(og, oa, mask, aid, (h2, h))
    assert not torch.allclose(v1[:, 0], v2[:, 0])  # agent 0 hears of it


def test_index_inputs(left):
    assert make(left, index="mask").mlp_m[0].in_features == 33
    assert make(left, index="onehot").mlp_m[0].in_features == 3
    assert set(METHODS) == {"gat", "commnet", "g2anet", "gat-nocomm", "gat-onehot"}


def test_gae_by_hand():
    r = [torch.tensor([1.0]), torch.tensor([0.0]), torch.tensor([2.0])]
    v = [torch.tensor([0.5]), torch.tensor([0.2]), torch.tensor([0.1])]
    d = [torch.tensor([0.0]), torch.tensor([1.0]), torch.tensor([0.0])]
    nv, g = torch.tensor([0.3]), 0.7
    a = gae(r, v, d, nv, g, 1.0)
    # lambda 1: the discounted return to the episode's end (or the bootstrap) minus V.
    exp2 = 2.0 + g * 0.3 - 0.1
    exp1 = 0.0 - 0.2  # the episode ends with step 1
    exp0 = (1.0 + g * 0.2 - 0.5) + g * exp1  # delta_0 + gamma * A_1
    torch.testing.assert_close(a[:, 0], torch.tensor([exp0, exp1, exp2]))


def test_a2c_step_learns_a_trivial_bandit(left):
    """Reward 1 for "still", 0 otherwise, episodes of one step: a few A2C
    updates move the parameters, lower the value loss and raise P(still)."""
    torch.manual_seed(4)
    v = usar.VecGraphEnv(n_envs=4, region="left", seed=7)
    net = make(left, n_actions=v.n_actions)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    args = types.SimpleNamespace(gamma=0.7, lam=1.0, value_coef=0.5, entropy_coef=0.0)
    obs = observe(v)
    before = [p.detach().clone() for p in net.parameters()]
    still = v.still
    p0 = vl0 = None
    for it in range(25):
        dist, value, _ = net(*obs, net.initial_state(4))
        act = dist.sample()
        r = (act == still).float()
        done = torch.ones(4, 3)
        loss, parts = a2c_loss([dist.log_prob(act)], [value], [dist.entropy()], [r], [done], torch.zeros(4, 3), args)
        if it == 0:
            p0, vl0 = float(dist.probs[..., still].mean()), parts["value"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    dist, value, _ = net(*obs, net.initial_state(4))
    assert any(not torch.equal(a, b) for a, b in zip(before, net.parameters()))
    assert float(dist.probs[..., still].mean()) > p0 + 0.1
    assert float((value - dist.probs[..., still]).pow(2).mean()) < vl0


def test_bootstrap():
    assert bootstrap_ci([1.0] * 10) == (1.0, 1.0, 1.0)
    m, lo, hi = bootstrap_ci(np.arange(10.0), seed=1)
    assert m == 4.5 and lo <= m <= hi


def test_grid_sized_conv_as_product_equals_the_conv():
    net = GridNet()
    x = torch.rand(4, 32, ROWS, COLS)
    direct = net.conv3(x).flatten(1)
    prod = torch.nn.functional.linear(x.flatten(1), net.conv3.weight.flatten(1), net.conv3.bias)
    torch.testing.assert_close(direct, prod, rtol=1e-4, atol=1e-5)


def test_grid_net_shapes_and_bc_step():
    torch.manual_seed(5)
    net = GridNet()
    obs = torch.randint(0, 4, (16, ROWS, COLS, CH), dtype=torch.uint8)
    logits, value = net(obs)
    assert logits.shape == (16, N_ACTIONS) and value.shape == (16,)
    target = torch.randint(0, N_ACTIONS, (16,))
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    first = None
    for _ in range(30):
        loss = torch.nn.functional.cross_entropy(net(obs)[0], target)  # eq. 5.2
        first = first if first is not None else float(loss)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert float(loss) < first
