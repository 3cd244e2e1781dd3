"""The thesis's graph-attention actor-critic (figure 4.1, table B.1) and the
communication modules it is compared with, in one network.

Per agent i the environment gives o_g (G x 14: its node's 13 features and an
"I am here" column, every other row zero), o_a (6: carried type, role) and
the action mask m (G + 5). The network, shared by every agent:

1. communication on observations (``comm="maxpool"``, eq. 4.2): o_g of every
   agent max-pooled into one graph observation; ``comm`` of ``none``,
   ``commnet`` or ``g2anet`` keeps each agent's own o_g here;
2. two GAT layers over the room graph (torch-geometric ``GATConv``, 1 head,
   LeakyReLU 0.2, 14 -> 14 channels, self-loops, ELU between the layers),
   eq. 4.3-4.5; with max-pooling every agent of an environment holds the
   same graph, so the layers and the graph MLP run once per environment;
3. three feature MLPs of two 256-wide layers: over the flattened graph
   features, over the agent features, and over the index, which is the action
   mask (``index="mask"``, the thesis's) or a one-hot agent id
   (``index="onehot"``, plain agent indexing); concatenated (eq. 4.10);
4. an LSTM cell of 256 (eq. 4.11);
5. ``commnet``: the mean of the other agents' hidden states appended to h
   (CommNet's message); ``g2anet``: G2ANet's two-stage attention over the
   other agents' hidden states (a bidirectional GRU over the pairs (h_i, h_j)
   and a hard Gumbel-softmax gate, then scaled dot-product soft attention)
   appended to h;
6. linear value and policy heads (eq. 4.12); invalid actions masked.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn
from torch_geometric.nn import GATConv

F_G = 14  # node features + "I am here"
F_A = 6
HIDDEN = 256


def mlp2(d_in: int, width: int = HIDDEN) -> nn.Sequential:
    return nn.Sequential(nn.Linear(d_in, width), nn.ReLU(), nn.Linear(width, width), nn.ReLU())


class G2AComm(nn.Module):
    """G2ANet's message: hard attention (bi-GRU over (h_i, h_j), Gumbel-softmax
    keep/drop) times soft attention (q_i . k_j / sqrt(d)) over j != i."""

    def __init__(self, d: int = HIDDEN, att: int = 64) -> None:
        super().__init__()
        self.gru = nn.GRU(2 * d, att, batch_first=True, bidirectional=True)
        self.hard = nn.Linear(2 * att, 2)
        self.q = nn.Linear(d, att, bias=False)
        self.k = nn.Linear(d, att, bias=False)
        self.v = nn.Linear(d, d)
        self.att = att

    def forward(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        b, n, d = h.shape  # (B, N, d)
        others = torch.stack([torch.cat([h[:, :j], h[:, j + 1 :]], 1) for j in range(n)], 1)  # (B, N, N-1, d)
        pairs = torch.cat([h[:, :, None].expand(-1, -1, n - 1, -1), others], -1).reshape(b * n, n - 1, 2 * d)
        g, _ = self.gru(pairs)
        w_hard = F.gumbel_softmax(self.hard(g), tau=1.0, hard=True)[..., 1].reshape(b, n, n - 1)
        q = self.q(h)[:, :, None]  # (B, N, 1, att)
        k = self.k(others)  # (B, N, N-1, att)
        w_soft = torch.softmax((q * k).sum(-1) / self.att**0.5, -1)
        w = w_hard * w_soft
        return (w[..., None] * self.v(others)).sum(2), w


class GraphActorCritic(nn.Module):
    def __init__(
        self,
        edge_index: torch.Tensor,
        n_nodes: int,
        n_agents: int,
        n_actions: int,
        comm: str = "maxpool",
        index: str = "mask",
        gat_layers: int = 2,
    ) -> None:
        super().__init__()
        assert comm in ("maxpool", "none", "commnet", "g2anet"), comm
        assert index in ("mask", "onehot"), index
        self.comm, self.index = comm, index
        self.G, self.N, self.A = n_nodes, n_agents, n_actions
        self.register_buffer("edge_index", edge_index)
        self.gats = nn.ModuleList(
            [GATConv(F_G, F_G, heads=1, negative_slope=0.2, add_self_loops=True) for _ in range(gat_layers)]
        )
        self.mlp_g = mlp2(n_nodes * F_G)
        self.mlp_m = mlp2(n_actions if index == "mask" else n_agents)
        self.mlp_a = mlp2(F_A)
        self.lstm = nn.LSTMCell(3 * HIDDEN, HIDDEN)
        d_head = HIDDEN * (2 if comm in ("commnet", "g2anet") else 1)
        if comm == "g2anet":
            self.g2a = G2AComm()
        self.pi = nn.Linear(d_head, n_actions)
        self.v = nn.Linear(d_head, 1)
        self._ei_cache: dict[int, torch.Tensor] = {}

    def batched_edges(self, n_graphs: int) -> torch.Tensor:
        ei = self._ei_cache.get(n_graphs)
        if ei is None:
            off = (torch.arange(n_graphs) * self.G).repeat_interleave(self.edge_index.shape[1])
            ei = self.edge_index.repeat(1, n_graphs) + off
            self._ei_cache[n_graphs] = ei
        return ei

    def initial_state(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        z = torch.zeros(batch, self.N, HIDDEN)
        return z, z.clone()

    def graph_features(self, og: torch.Tensor, return_attention: bool = False):
        """og (B, N, G, 14) -> (B, N, G, 14) after communication and the GAT layers."""
        b = og.shape[0]
        # After max-pooling every agent holds the same graph observation, so
        # the GAT layers run once per environment and the result is shared.
        n = 1 if self.comm == "maxpool" else self.N
        if self.comm == "maxpool":
            og = og.max(1, keepdim=True).values
        x = og.reshape(-1, F_G)
        ei = self.batched_edges(b * n)
        att = []
        for k, gat in enumerate(self.gats):
            if return_attention:
                x, (e, a) = gat(x, ei, return_attention_weights=True)
                att.append((e, a))
            else:
                x = gat(x, ei)
            if k < len(self.gats) - 1:
                x = F.elu(x)
        x = x.reshape(b, n, self.G, F_G).expand(-1, self.N, -1, -1)
        return (x, att) if return_attention else x

    def forward(self, og, oa, mask, agent_id, state):
        """One step for B environments of N agents: og (B, N, G, 14), oa (B, N, 6),
        mask (B, N, A) 0/1, agent_id (B, N, N), state (h, c) each (B, N, 256).
        Returns the masked categorical, the value (B, N) and the new state."""
        b = og.shape[0]
        g = self.graph_features(og)
        if self.comm == "maxpool":  # one graph embedding per environment, shared by its agents
            eg = self.mlp_g(g[:, :1].reshape(b, 1, -1)).expand(-1, self.N, -1)
        else:
            eg = self.mlp_g(g.reshape(b, self.N, -1))
        idx = mask.float() if self.index == "mask" else agent_id
        x = torch.cat([eg, self.mlp_m(idx), self.mlp_a(oa)], -1)
        h, c = state
        h, c = self.lstm(x.reshape(b * self.N, -1), (h.reshape(b * self.N, -1), c.reshape(b * self.N, -1)))
        h, c = h.reshape(b, self.N, -1), c.reshape(b, self.N, -1)
        z = h
        if self.comm == "commnet":
            msg = (h.sum(1, keepdim=True) - h) / max(self.N - 1, 1)
            z = torch.cat([h, msg], -1)
        elif self.comm == "g2anet":
            msg, _ = self.g2a(h)
            z = torch.cat([h, msg], -1)
        logits = self.pi(z).masked_fill(mask == 0, -1e9)
        return torch.distributions.Categorical(logits=logits), self.v(z).squeeze(-1), (h, c)

    def attention_by_feature(self, layer: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
        """w_P = W^T a_P and w_Q = W^T a_Q (eq. 4.16) of one GAT layer, each (14,).
        In torch-geometric's GATConv a_P is ``att_dst`` (the node attending) and
        a_Q ``att_src`` (its neighbour)."""
        gat = self.gats[layer]
        w = gat.lin.weight if hasattr(gat, "lin") and gat.lin is not None else gat.lin_src.weight  # (14 out, 14 in)
        w_p = (gat.att_dst.reshape(1, -1) @ w).reshape(-1)
        w_q = (gat.att_src.reshape(1, -1) @ w).reshape(-1)
        return w_p.detach(), w_q.detach()
