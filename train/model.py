"""SMAAC's networks (graph attention with the adjacency as the attention mask).

As the official implementation (KAIST-AILab/SMAAC): pre-norm multi-head attention and
feed-forward sub-layers, each closed by a GRU gate; an encoder (linear + `enc_blocks`
blocks) shared by the actor (`actor_blocks` blocks, a per-node scalar, concatenated with the
topology vector, then mean and log-std of the goal) and the twin critics (`critic_blocks`
block, a per-node scalar, concatenated with the goal). Widths and depths are parameters:
the official WCCI setting is width 128, 8 heads, 6 + 3 + 1 blocks.
"""
import math

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from torch.distributions.normal import Normal


class Residual(nn.Module):
    """x + y: the cheaper alternative to the GRU gate (a third of the linear layers)."""

    def forward(self, x, y):
        return x + y


def make_gate(kind, d):
    return GRUGate(d) if kind == "gru" else Residual()


class GRUGate(nn.Module):
    def __init__(self, d):
        super().__init__()
        self.w_r = nn.Linear(d, d, bias=False)
        self.u_r = nn.Linear(d, d, bias=False)
        self.w_z = nn.Linear(d, d)
        self.u_z = nn.Linear(d, d, bias=False)
        self.w_g = nn.Linear(d, d, bias=False)
        self.u_g = nn.Linear(d, d, bias=False)
        with torch.no_grad():
            self.w_z.bias.fill_(-2.0)  # start close to the identity

    def forward(self, x, y):
        z = torch.sigmoid(self.w_z(y) + self.u_z(x))
        r = torch.sigmoid(self.w_r(y) + self.u_r(x))
        h = torch.tanh(self.w_g(y) + self.u_g(r * x))
        return (1.0 - z) * x + z * h


class MaskedAttention(nn.Module):
    """Multi-head self-attention restricted to the adjacency, computed on its edge list
    (the graphs are sparse: a node links to a handful of others, so this costs O(edges)
    instead of O(nodes^2)). Logits are clipped to [-30, 30] so that the softmax needs no
    per-node maximum (exp stays finite, every node has its self-loop): the same arithmetic
    in PyTorch and in the exported ONNX graph (Gather, Exp, ScatterElements add).
"""

    def __init__(self, d, heads, gate="gru"):
        super().__init__()
        self.heads = heads
        self.dk = max(d // 4, 8)
        self.q = nn.Linear(d, heads * self.dk)
        self.k = nn.Linear(d, heads * self.dk)
        self.v = nn.Linear(d, heads * self.dk)
        for lin in (self.q, self.k, self.v):
            nn.init.normal_(lin.weight, mean=0.0, std=math.sqrt(2.0 / (d + self.dk)))
        self.fc = nn.Linear(heads * self.dk, d)
        nn.init.xavier_normal_(self.fc.weight)
        self.ln = nn.LayerNorm(d)
        self.gate = make_gate(gate, d)

    def forward(self, x, graph):
        # x: B, N, d ; graph: (dst, src) node indices of the edges in the flattened batch, or
        # the B, N, N 0/1 mask of the same edges (`dense_graph`), or their PackedMasks
        if isinstance(graph, torch.Tensor):
            return self.dense(x, graph)
        if isinstance(graph, PackedMasks):
            return self.packed(x, graph)
        dst, src = graph
        b, n, d = x.shape
        hd = self.heads * self.dk
        h = self.ln(x).reshape(b * n, d)
        q = self.q(h).view(b * n, self.heads, self.dk)
        k = self.k(h).view(b * n, self.heads, self.dk)
        v = self.v(h).view(b * n, self.heads, self.dk)
        logit = (q.index_select(0, dst) * k.index_select(0, src)).sum(-1) / math.sqrt(self.dk)
        w = torch.exp(torch.clamp(logit, -30.0, 30.0))  # E, H
        denom = torch.zeros(b * n, self.heads, dtype=x.dtype, device=x.device).scatter_add(0, dst.unsqueeze(1).expand(-1, self.heads), w)
        msg = (w.unsqueeze(-1) * v.index_select(0, src)).reshape(-1, hd)
        out = torch.zeros(b * n, hd, dtype=x.dtype, device=x.device).scatter_add(0, dst.unsqueeze(1).expand(-1, hd), msg)
        out = out.view(b * n, self.heads, self.dk) / denom.unsqueeze(-1)
        out = out.reshape(b, n, hd)
        return self.gate(x, F.relu(self.fc(out)))

    def dense(self, x, mask):
        """The same attention as the edge list, as masked B, H, N, N products: more arithmetic,
        but matrix products, and no scatter (ONNX Runtime's CPU scatter-add, half of the
        edge-list graph's time, made a WCCI decision twice as slow: 2.3 vs 1.1 ms; a padded
        neighbour list, TopK and gathers, was slower still). Training keeps the edge list; the
        export uses `packed`, which computes about a sixth of these products on WCCI."""
        b, n, d = x.shape
        hd = self.heads * self.dk
        h = self.ln(x)
        q, k, v = (lin(h).view(b, n, self.heads, self.dk).transpose(1, 2) for lin in (self.q, self.k, self.v))
        logit = torch.matmul(q, k.transpose(-1, -2)) / math.sqrt(self.dk)  # B, H, dst, src
        w = torch.exp(torch.clamp(logit, -30.0, 30.0)) * mask.unsqueeze(1)
        out = torch.matmul(w, v) / w.sum(-1, keepdim=True)
        out = out.transpose(1, 2).reshape(b, n, hd)
        return self.gate(x, F.relu(self.fc(out)))

    def packed(self, x, g):
        """The same attention in the export's packed form (`PackedGraph`): a node's edges are
        the nodes of its own substation (on its bus) and the other end of its line, so each
        block of substations attends to its own nodes and to the far ends of its lines, as one
        small dense product. Gathers with constant indices, no scatter. The masked softmax is
        one Softmax over the block's keys (masked keys get MASKED: their weight is exactly 0)."""
        # x: B * P rows in block order (`node_rows`: padding slots repeat a node)
        pk, h, dk = g.packing, self.heads, self.dk
        y = self.ln(x)
        q = self.by_head(F.linear(y, *self.heads_innermost(self.q)), 1).reshape(h, -1, pk.size, dk)  # H, B * blocks, S, dk
        # keys and values: each block's rows are gathered while whole, then split by head
        kv = F.linear(y, *self.heads_innermost(self.k, self.v)).reshape(-1, pk.blocks * pk.size, 2 * h * dk).index_select(1, pk.key_slot)
        kv = self.by_head(kv, 2).reshape(2 * h, -1, pk.keys, dk)
        k, v = kv[:h], kv[h:]  # H, B * blocks, K, dk
        logit = torch.matmul(q, k.transpose(-1, -2)) / math.sqrt(dk)  # H, B * blocks, S, K
        att = torch.softmax(torch.clamp(logit, -30.0, 30.0) + g.mask, -1)
        out = torch.matmul(att, v).reshape(h, -1, dk).permute(1, 2, 0).reshape(-1, h * dk)  # B * P rows of (dk, H)
        d = self.fc.out_features
        fc = self.fc.weight.view(d, h, dk).transpose(1, 2).reshape(d, h * dk)  # the same layer, on (dk, H) inputs
        return self.gate(x, F.relu(F.linear(out, fc, self.fc.bias)))

    def heads_innermost(self, *lins):
        """The weight and bias of `lins` (projections of this layer, stacked) with their outputs
        reordered (dk, layer, head): the heads are then the innermost axis, which ONNX Runtime
        moves outwards with its SIMD transpose, where moving blocks of dk floats copies them one
        by one (10-30 us per transpose on WCCI). The export keeps the reordering in the graph
        (no constant folding), so the file's initializers stay the trained parameters; ONNX
        Runtime folds it when it loads the file."""
        h, dk, d = self.heads, self.dk, lins[0].in_features
        w = torch.cat([lin.weight for lin in lins]).view(len(lins), h, dk, d).permute(2, 0, 1, 3).reshape(len(lins) * h * dk, d)
        b = torch.cat([lin.bias for lin in lins]).view(len(lins), h, dk).permute(2, 0, 1).reshape(-1)
        return w, b

    def by_head(self, t, layers):
        """Rows of (dk, layer, head) outputs (`heads_innermost`) as (layer x head, rows, dk)."""
        return t.reshape(-1, self.dk, layers * self.heads).permute(2, 0, 1)


# the keys of a block are padded to a multiple of the CPU's vector width (8 floats with AVX2):
# MLAS's softmax and products then have no ragged tail (on WCCI 30 -> 32 keys, a call 3-6 %
# faster)
KEY_ALIGN = 8
# a masked logit: far below the clipped ones (+-30), so its softmax weight is exactly 0
MASKED = -1e4


class PackedGraph:
    """The export's form of the attention for one grid, from its element layout (Grid2Op's
    `sub_info` and line-end positions). The adjacency links only elements of one substation (on
    the same bus) and the two ends of a line, so the substations are packed (first fit, largest
    first) into blocks of the largest one's size, and each block's nodes attend to its keys:
    its own nodes, then the far ends of its lines. On WCCI 36 substations of up to 17 elements
    fill 11 blocks with at most 13 line ends each: 11 x 17 x 32 products per head (17 + 13 keys,
    padded to KEY_ALIGN) instead of 177 x 177. The indices are constants of the exported graph; its inputs stay (features,
    adjacency, topology), and it reads the adjacency only where the grid can have an edge."""

    def __init__(self, sub_info, line_ends):
        n = int(sum(sub_info))
        start = np.concatenate([[0], np.cumsum(sub_info)[:-1]]).astype(int)
        sub_of = np.repeat(np.arange(len(sub_info)), sub_info)
        far = np.full(n, -1)
        for o, e in line_ends:
            if sub_of[o] != sub_of[e]:  # a line inside one substation is already among its nodes
                far[o], far[e] = e, o
        size = max(sub_info)
        bins = []  # [room left, substations]
        for sub in sorted((s for s in range(len(sub_info)) if sub_info[s]), key=lambda s: (-sub_info[s], s)):
            fit = next((b for b in bins if b[0] >= sub_info[sub]), None)
            if fit is None:
                fit = [size, []]
                bins.append(fit)
            fit[0] -= sub_info[sub]
            fit[1].append(sub)
        node = np.full((len(bins), size), -1)
        for b, (_, subs) in enumerate(bins):
            nodes = np.concatenate([np.arange(start[sub], start[sub] + sub_info[sub]) for sub in subs])
            node[b, :len(nodes)] = nodes
        slot = np.empty(n, int)
        real = node.reshape(-1) >= 0
        slot[node.reshape(-1)[real]] = np.nonzero(real)[0]
        # each block's keys: its own slots, then the far end of each of its lines (a query slot
        # of the block that owns that node)
        extra = [[(a, far[i]) for a, i in enumerate(node[b]) if i >= 0 and far[i] >= 0] for b in range(len(bins))]
        keys = size + max((len(e) for e in extra), default=0)
        keys = -(-keys // KEY_ALIGN) * KEY_ALIGN  # the extra keys are masked
        key_slot = np.zeros((len(bins), keys), int)
        column = np.zeros((len(bins), size, keys), int)  # the adjacency column read (row: the slot's node)
        valid = np.zeros((len(bins), size, keys), np.float32)
        pad = np.zeros((len(bins), size, keys), np.float32)
        for b in range(len(bins)):
            key_slot[b, :size] = b * size + np.arange(size)
            for a, i in enumerate(node[b]):
                for c, j in enumerate(node[b]):
                    if i >= 0 and j >= 0 and sub_of[i] == sub_of[j]:
                        column[b, a, c], valid[b, a, c] = j, 1.0
                if i < 0:  # a padding slot attends to itself, so that no softmax is empty
                    pad[b, a, a] = 1.0
            for e, (a, j) in enumerate(extra[b]):
                key_slot[b, size + e] = slot[j]
                column[b, a, size + e], valid[b, a, size + e] = j, 1.0
        self.blocks, self.size, self.keys, self.n = len(bins), size, keys, n
        self.node_of_slot = torch.tensor(np.maximum(node.reshape(-1), 0))
        self.slot_of_node = torch.tensor(slot)
        self.key_slot = torch.tensor(key_slot.reshape(-1))
        # the adjacency entry each slot reads at each key of its block (row: its node; column:
        # the key's node), in the flattened N x N
        self.entry = (self.node_of_slot.unsqueeze(1) * n + torch.tensor(column.reshape(len(bins) * size, keys))).reshape(-1)
        self.valid = torch.tensor(valid)  # blocks, S, K
        self.pad = torch.tensor(pad)

    @classmethod
    def of_layout(cls, layout):
        """From the grid's layout (`gridagent_py.Env(env_dir).layout_json()`, parsed)."""
        ends = list(zip(layout["line_or_pos_topo_vect"], layout["line_ex_pos_topo_vect"], strict=False))
        return cls(layout["sub_info"], ends)

    def masks(self, adj):
        """The packed attention's additive mask (B * blocks, S, K): 0 where a slot attends to a
        key, MASKED elsewhere (padding attends to itself only). A node must attend to itself
        (`agent::features::adjacency` sets the diagonal): a row with no key allowed would average
        every key here, where the edge list divides 0 by 0."""
        # one GatherElements from the flattened N x N (ONNX Runtime's Gather copies element by
        # element, and copying the P whole rows first copied 130 kB per WCCI call)
        flat = adj.reshape(adj.shape[0], self.n * self.n)
        read = torch.gather(flat, 1, self.entry.expand(adj.shape[0], -1)) > 0  # B, P * K
        allowed = read.to(torch.float32).reshape(-1, self.blocks, self.size, self.keys) * self.valid + self.pad
        return PackedMasks(self, ((1.0 - allowed) * MASKED).reshape(-1, self.size, self.keys))


class PackedMasks:
    """A batch's mask in the packed form, and its packing."""

    def __init__(self, packing, mask):
        self.packing, self.mask = packing, mask


def node_rows(features, graph):
    """The input as the attention's form takes it: B, N, F, or, in the packed form, B * P rows
    in block order (each Linear then runs as one Gemm in ONNX Runtime: on WCCI a call takes 7 %
    less than with MatMul + Add)."""
    if not isinstance(graph, PackedMasks):
        return features
    return features.index_select(1, graph.packing.node_of_slot).reshape(-1, features.shape[-1])


def per_node(h, down, topo, graph):
    """`down`'s scalar per node, as the topology's B, N (from B, N, d, or from the packed
    form's B * P rows in block order)."""
    if not isinstance(graph, PackedMasks):
        return down(h).reshape(topo.shape)
    pk = graph.packing
    return down(h).reshape(-1, pk.blocks * pk.size).index_select(1, pk.slot_of_node)


class FeedForward(nn.Module):
    def __init__(self, d, gate="gru"):
        super().__init__()
        self.w1 = nn.Linear(d, d)
        self.w2 = nn.Linear(d, d)
        self.ln = nn.LayerNorm(d, eps=1e-6)
        self.gate = make_gate(gate, d)

    def forward(self, x):
        return self.gate(x, F.relu(self.w2(F.relu(self.w1(self.ln(x))))))


class GATBlock(nn.Module):
    def __init__(self, d, heads, gate="gru"):
        super().__init__()
        self.att = MaskedAttention(d, heads, gate)
        self.ffn = FeedForward(d, gate)

    def forward(self, x, mask_bias):
        return self.ffn(self.att(x, mask_bias))


def dense_graph(adj):
    """The edges of `mask_bias` as a B, N, N 0/1 float mask (what the exported ONNX graph uses)."""
    return (adj > 0).to(torch.float32)


def graph_of(adj, form):
    """The graph in the attention's form: None, the edge list (training); "dense", the N x N
    mask; a PackedGraph, its packed masks (the export)."""
    if isinstance(form, PackedGraph):
        return form.masks(adj)
    return dense_graph(adj) if form == "dense" else mask_bias(adj)


def mask_bias(adj):
    """The edge list of a batch of 0/1 adjacencies (B, N, N): (destination, source) node
    indices in the flattened batch (node i of sample b is b * N + i)."""
    n = adj.shape[1]
    idx = torch.nonzero(adj > 0)
    base = idx[:, 0] * n
    return base + idx[:, 1], base + idx[:, 2]


class Encoder(nn.Module):
    def __init__(self, in_dim, d, heads, blocks, gate="gru"):
        super().__init__()
        self.inp = nn.Linear(in_dim, d)
        self.blocks = nn.ModuleList([GATBlock(d, heads, gate) for _ in range(blocks)])

    def forward(self, x, bias):
        x = self.inp(x)
        for blk in self.blocks:
            x = blk(x, bias)
        return x


class Actor(nn.Module):
    def __init__(self, d, heads, blocks, n_nodes, goal_dim, gate="gru", log_std_min=-10.0, log_std_max=1.0,
                 mu_bias=0.0, log_std_bias=0.0):
        super().__init__()
        self.blocks = nn.ModuleList([GATBlock(d, heads, gate) for _ in range(blocks)])
        self.down = nn.Linear(d, 1)
        self.mu = nn.Linear(2 * n_nodes, goal_dim)
        self.log_std = nn.Linear(2 * n_nodes, goal_dim)
        # a prior towards "keep every element on bus 1" (tanh(mu) below the bus threshold):
        # an untrained policy then mostly leaves the grid as it is instead of splitting it
        with torch.no_grad():
            self.mu.bias.fill_(mu_bias)
            self.log_std.bias.fill_(log_std_bias)
        self.log_std_min, self.log_std_max = log_std_min, log_std_max

    def forward(self, h, topo, bias):
        for blk in self.blocks:
            h = blk(h, bias)
        x = torch.cat([per_node(h, self.down, topo, bias), topo], dim=-1)
        x = F.leaky_relu(x)
        mu = self.mu(x)
        log_std = torch.clamp(self.log_std(x), self.log_std_min, self.log_std_max)
        return mu, log_std

    def mean(self, h, topo, bias):
        mu, _ = self.forward(h, topo, bias)
        return torch.tanh(mu)

    def sample(self, h, topo, bias):
        mu, log_std = self.forward(h, topo, bias)
        return torch.tanh(Normal(mu, log_std.exp()).sample())

    def rsample(self, h, topo, bias, eps=1e-5):
        mu, log_std = self.forward(h, topo, bias)
        normal = Normal(mu, log_std.exp())
        z = normal.rsample()
        a = torch.tanh(z)
        log_pi = (normal.log_prob(z) - torch.log(1 - a.pow(2) + eps)).sum(1, keepdim=True)
        return a, log_pi


class SoftQ(nn.Module):
    def __init__(self, d, heads, blocks, n_nodes, goal_dim, gate="gru"):
        super().__init__()
        self.blocks = nn.ModuleList([GATBlock(d, heads, gate) for _ in range(blocks)])
        self.down = nn.Linear(d, 1)
        concat = n_nodes + goal_dim
        self.out = nn.Linear(concat, max(concat // 4, 8))
        self.out2 = nn.Linear(max(concat // 4, 8), 1)

    def forward(self, h, goal, bias):
        for blk in self.blocks:
            h = blk(h, bias)
        x = torch.cat([self.down(h).squeeze(-1), goal], dim=1)
        return self.out2(F.leaky_relu(self.out(x)))

    def values(self, h, goals, bias):
        """Q of several goals per state, goals B, M, G -> B, M: the graph blocks run once per
        state (the goal only enters the output layers)."""
        for blk in self.blocks:
            h = blk(h, bias)
        node = self.down(h).squeeze(-1)
        x = torch.cat([node.unsqueeze(1).expand(-1, goals.shape[1], -1), goals], dim=-1)
        return self.out2(F.leaky_relu(self.out(x))).squeeze(-1)


class TwinQ(nn.Module):
    def __init__(self, *args):
        super().__init__()
        self.q1 = SoftQ(*args)
        self.q2 = SoftQ(*args)

    def forward(self, h, goal, bias):
        return self.q1(h, goal, bias), self.q2(h, goal, bias)

    def min_q(self, h, goal, bias):
        q1, q2 = self.forward(h, goal, bias)
        return torch.min(q1, q2)

    def min_values(self, h, goals, bias):
        return torch.min(self.q1.values(h, goals, bias), self.q2.values(h, goals, bias))


class GoalPolicy(nn.Module):
    """What serving needs: features, adjacency, topology -> tanh(mu). Exported to ONNX."""

    def __init__(self, encoder, actor, form=None):
        super().__init__()
        self.encoder = encoder
        self.actor = actor
        # the attention's form (the same function, see graph_of): the export sets a PackedGraph
        self.form = form

    def forward(self, features, adjacency, topology):
        bias = graph_of(adjacency, self.form)
        return self.actor.mean(self.encoder(node_rows(features, bias), bias), topology, bias)
