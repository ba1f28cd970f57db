"""The imitation run's exported policy: a choice among configurations (keep, or one
substation's split) composed into a goal, its voting ensemble, and the checkpoint reader.
`train/clone.py` trains it, `train/finetune.py` fine-tunes it, `train/export.py` exports it;
none of them needs the others for it."""
import torch
import torch.nn as nn
import torch.nn.functional as F

from .model import Encoder, GATBlock, graph_of, node_rows, per_node

VALUE = 0.8  # the goal entries' magnitude (SmaacSim's goals use the same)


class ConfigHead(nn.Module):
    """Graph-attention blocks, a per-node scalar concatenated with the topology, one logit
    per configuration (the actor's shape, with configurations in place of goal entries)."""

    def __init__(self, d, heads, blocks, n_nodes, n_configs, gate):
        super().__init__()
        self.blocks = nn.ModuleList([GATBlock(d, heads, gate) for _ in range(blocks)])
        self.down = nn.Linear(d, 1)
        self.out = nn.Linear(2 * n_nodes, n_configs)

    def forward(self, h, topo, bias):
        for blk in self.blocks:
            h = blk(h, bias)
        return self.out(F.leaky_relu(torch.cat([per_node(h, self.down, topo, bias), topo], dim=-1)))

    def grow(self, n_configs):
        """More configurations: the known ones keep their weights, new ones start at the
        lowest logit so that they are not chosen before they are learnt."""
        old = self.out
        if n_configs <= old.out_features:
            return
        new = nn.Linear(old.in_features, n_configs)
        with torch.no_grad():
            new.weight.zero_()
            new.weight[: old.out_features] = old.weight
            new.bias.fill_(float(old.bias.min()) - 1.0)
            new.bias[: old.out_features] = old.bias
        self.out = new


class ConfigPolicy(nn.Module):
    """What is exported: (features, adjacency, topology) -> goal. `table` holds, per
    configuration, +1 / -1 (bus 2 / bus 1) on the entries of its substation and 0 elsewhere
    (row 0: keep everything); `nodes` the topology node each goal entry drives. A change is
    played only when its logit beats keeping the topology by more than `margin` (0: the plain
    argmax): without `simulate` at decision time, a wrong split costs more than a missed one,
    and the margin that serves best is chosen on the validation episodes."""

    def __init__(self, encoder, head, table, nodes, margin=0.0, form=None):
        super().__init__()
        self.encoder, self.head = encoder, head
        self.form = form  # the attention's form, as in GoalPolicy
        self.register_buffer("table", torch.as_tensor(table, dtype=torch.float32))
        self.register_buffer("nodes", torch.as_tensor(nodes, dtype=torch.long))
        self.register_buffer("margin", torch.tensor(float(margin)))

    def logits(self, features, adjacency, topology):
        bias = graph_of(adjacency, self.form)
        return self.head(self.encoder(node_rows(features, bias), bias), topology, bias)

    def compose(self, k, topology):
        cfg = self.table[k]
        current = torch.where(topology[:, self.nodes] > 0.5, VALUE, -VALUE)
        return torch.where(cfg != 0, cfg * VALUE, current)

    def choice(self, logits):
        change = logits[:, 1:].argmax(-1) + 1
        gain = logits[:, 1:].max(-1).values - logits[:, 0]
        return torch.where(gain > self.margin, change, torch.zeros_like(change))

    def forward(self, features, adjacency, topology):
        return self.compose(self.choice(self.logits(features, adjacency, topology)), topology)


class ConfigEnsemble(ConfigPolicy):
    """Several configuration policies of one run voting: the mean of their log-probabilities
    over the configurations they all know (the table only ever grows, so a later round's table
    starts with an earlier one's), then the same margin rule and goal. DAgger rounds of one
    recipe disagree on single hard states while scoring alike on average (validation swings by
    several points from round to round); averaging them keeps what they agree on."""

    def __init__(self, members, margin=0.0, form=None):
        k = min(len(m.table) for m in members)
        for i, m in enumerate(members[1:], 1):
            if not torch.equal(m.table[:k], members[0].table[:k]):
                raise ValueError(f"member {i}: its configuration table does not start with member 0's (not the same run)")
            if not torch.equal(m.nodes, members[0].nodes):
                raise ValueError(f"member {i}: its goal entries drive other topology nodes than member 0's")
        super().__init__(None, None, members[0].table[:k], members[0].nodes, margin, form)
        del self.encoder, self.head
        # an ensemble among the members gives its own members (each network one vote)
        nets = [pair for m in members for pair in (zip(m.encoders, m.heads, strict=False) if isinstance(m, ConfigEnsemble) else [(m.encoder, m.head)])]
        self.encoders = nn.ModuleList(e for e, _ in nets)
        self.heads = nn.ModuleList(h for _, h in nets)
        self.known = k  # configurations every member knows

    def logits(self, features, adjacency, topology):
        bias = graph_of(adjacency, self.form)
        k, rows = self.known, node_rows(features, bias)
        return torch.stack([F.log_softmax(h(e(rows, bias), topology, bias)[:, :k], dim=-1) for e, h in zip(self.encoders, self.heads, strict=False)]).mean(0)


def load_policy(checkpoint):
    ck = torch.load(checkpoint, map_location="cpu", weights_only=False)
    c = ck["cfg"]
    n = len(ck["table"][0])  # goal entries
    nodes = ck["nodes"]
    n_nodes = ck["head"]["out.weight"].shape[1] // 2
    f = ck["encoder"]["inp.weight"].shape[1]
    encoder = Encoder(f, c["width"], c["heads"], c["enc_blocks"], c["gate"])
    head = ConfigHead(c["width"], c["heads"], c["actor_blocks"], n_nodes, len(ck["table"]), c["gate"])
    encoder.load_state_dict(ck["encoder"])
    head.load_state_dict(ck["head"])
    assert len(nodes) == n
    return ConfigPolicy(encoder, head, ck["table"], nodes, ck.get("margin", 0.0)), ck
