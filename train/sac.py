"""SAC over goals (SMAAC): twin critics on the afterstate (encoder output, goal), target
networks with soft updates, learned entropy temperature, replay of semi-MDP transitions."""
import copy

import numpy as np
import torch
import torch.nn.functional as F

from .model import Actor, Encoder, GoalPolicy, TwinQ, mask_bias


class Replay:
    """Transitions (state, goal, reward, next state, died, demonstrated). Features are kept as float16 and
    adjacencies as packed bits: a WCCI state (177 nodes) then takes ~14 KB."""

    def __init__(self, capacity, n_nodes, feat_dim, goal_dim, seed):
        self.capacity, self.n, self.f = capacity, n_nodes, feat_dim
        self.size = 0
        self.pos = 0
        nbits = (n_nodes * n_nodes + 7) // 8
        self.x = np.zeros((capacity, n_nodes, feat_dim), np.float16)
        self.a = np.zeros((capacity, nbits), np.uint8)
        self.t = np.zeros((capacity, n_nodes), np.int8)
        self.x2 = np.zeros_like(self.x)
        self.a2 = np.zeros_like(self.a)
        self.t2 = np.zeros_like(self.t)
        self.g = np.zeros((capacity, goal_dim), np.float32)
        self.r = np.zeros((capacity,), np.float32)
        self.d = np.zeros((capacity,), np.float32)
        # 1 where the goal came from the demonstrator (python -m train --demo-prob)
        self.e = np.zeros((capacity,), np.float32)
        self.rng = np.random.default_rng(seed)

    def _pack(self, adj):
        return np.packbits(adj.reshape(-1) > 0)

    def add(self, s, g, r, s2, died, demo=False):
        i = self.pos
        self.x[i], self.a[i], self.t[i] = s[0], self._pack(s[1]), s[2]
        self.x2[i], self.a2[i], self.t2[i] = s2[0], self._pack(s2[1]), s2[2]
        self.g[i], self.r[i], self.d[i], self.e[i] = g, r, float(died), float(demo)
        self.pos = (self.pos + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def __len__(self):
        return self.size

    def sample(self, batch, device):
        idx = self.rng.integers(0, self.size, size=batch)
        nn2 = self.n * self.n

        def adj(a):
            return torch.from_numpy(np.unpackbits(a[idx], axis=1)[:, :nn2].reshape(batch, self.n, self.n).astype(np.float32))

        out = (
            torch.from_numpy(self.x[idx].astype(np.float32)), adj(self.a), torch.from_numpy(self.t[idx].astype(np.float32)),
            torch.from_numpy(self.g[idx]), torch.from_numpy(self.r[idx]).unsqueeze(1),
            torch.from_numpy(self.x2[idx].astype(np.float32)), adj(self.a2), torch.from_numpy(self.t2[idx].astype(np.float32)),
            torch.from_numpy(self.d[idx]).unsqueeze(1), torch.from_numpy(self.e[idx]).unsqueeze(1),
        )
        return [o.to(device) for o in out]

    def state_dict(self):
        keys = ["x", "a", "t", "x2", "a2", "t2", "g", "r", "d", "e"]
        return {k: getattr(self, k)[: self.size] for k in keys} | {"pos": self.pos, "size": self.size, "rng": self.rng.bit_generator.state}

    def load_state_dict(self, st):
        for k in ["x", "a", "t", "x2", "a2", "t2", "g", "r", "d", "e"]:
            if k in st:  # replays saved before demonstrations have no "e": all zero
                getattr(self, k)[: st["size"]] = st[k]
        self.pos, self.size = int(st["pos"]), int(st["size"])
        self.rng.bit_generator.state = st["rng"]


class SMAAC:
    def __init__(self, n_nodes, feat_dim, goal_dim, cfg, device):
        self.cfg, self.device = cfg, device
        d, h = cfg["width"], cfg["heads"]
        gate = cfg.get("gate", "gru")
        self.encoder = Encoder(feat_dim, d, h, cfg["enc_blocks"], gate).to(device)
        self.target_encoder = copy.deepcopy(self.encoder)
        self.actor = Actor(d, h, cfg["actor_blocks"], n_nodes, goal_dim, gate,
                           mu_bias=cfg.get("mu_bias_init", 0.0), log_std_bias=cfg.get("log_std_bias_init", 0.0)).to(device)
        self.q = TwinQ(d, h, cfg["critic_blocks"], n_nodes, goal_dim, gate).to(device)
        self.target_q = copy.deepcopy(self.q)
        for p in list(self.target_encoder.parameters()) + list(self.target_q.parameters()):
            p.requires_grad_(False)
        self.log_alpha = torch.tensor([cfg["init_log_alpha"]], device=device, requires_grad=True)
        self.target_entropy = cfg["target_entropy_scale"] * goal_dim
        lr = cfg["lr"]
        self.opt_q = torch.optim.Adam(self.q.parameters(), lr=lr)
        self.opt_enc = torch.optim.Adam(self.encoder.parameters(), lr=lr)
        self.opt_actor = torch.optim.Adam(self.actor.parameters(), lr=lr)
        self.opt_alpha = torch.optim.Adam([self.log_alpha], lr=lr)
        self.updates = 0

    def policy(self):
        return GoalPolicy(self.encoder, self.actor)

    @torch.no_grad()
    def act(self, state, deterministic):
        x, a, t = (torch.from_numpy(s).float().unsqueeze(0).to(self.device) for s in state)
        bias = mask_bias(a)
        h = self.encoder(x, bias)
        goal = self.actor.mean(h, t, bias) if deterministic else self.actor.sample(h, t, bias)
        return goal.squeeze(0).cpu().numpy()

    def update(self, replay):
        cfg = self.cfg
        x, a, t, g, r, x2, a2, t2, d, e = replay.sample(cfg["batch"], self.device)
        b1, b2 = mask_bias(a), mask_bias(a2)
        gamma, alpha = cfg["gamma"], self.log_alpha.exp().detach()
        # critics (and the encoder through them)
        h = self.encoder(x, b1)
        with torch.no_grad():
            h2 = self.encoder(x2, b2)
            g2, logp2 = self.actor.rsample(h2, t2, b2)
            target = self.target_q.min_q(self.target_encoder(x2, b2), g2, b2) - alpha * logp2
            y = r + (1.0 - d) * gamma * target
        q1, q2 = self.q(h, g, b1)
        q_loss = F.mse_loss(q1, y) + F.mse_loss(q2, y)
        self.opt_q.zero_grad()
        self.opt_enc.zero_grad()
        q_loss.backward()
        self.opt_enc.step()
        self.opt_q.step()
        self.updates += 1
        info = {"q1": q1.mean().item(), "q2": q2.mean().item(), "q_loss": q_loss.item()}
        if self.updates % cfg["actor_delay"] == 0:
            h = self.encoder(x, b1)
            g_new, logp = self.actor.rsample(h, t, b1)
            q_new = self.q.min_q(h, g_new, b1)
            actor_loss = (alpha * logp - q_new).mean()
            bc = cfg.get("bc_weight", 0.0)
            if bc > 0 and e.any():
                # Q-filtered behaviour cloning (Nair et al. 2018): the deterministic goal moves
                # towards a demonstrated goal only where the critic rates that goal higher
                with torch.no_grad():
                    keep = e * (self.q.min_q(h, g, b1) > q_new).float()
                err = ((self.actor.mean(h, t, b1) - g) ** 2).sum(dim=1, keepdim=True)
                actor_loss = actor_loss + bc * (keep * err).sum() / e.sum()
            self.opt_enc.zero_grad()
            self.opt_actor.zero_grad()
            actor_loss.backward()
            self.opt_enc.step()
            self.opt_actor.step()
            tau = cfg["tau"]
            with torch.no_grad():
                for tp, p in zip(self.target_q.parameters(), self.q.parameters(), strict=False):
                    tp.mul_(1 - tau).add_(tau * p)
                for tp, p in zip(self.target_encoder.parameters(), self.encoder.parameters(), strict=False):
                    tp.mul_(1 - tau).add_(tau * p)
            alpha_loss = self.log_alpha * (-logp.detach() - self.target_entropy).mean()
            self.opt_alpha.zero_grad()
            alpha_loss.backward()
            self.opt_alpha.step()
            info |= {"actor_loss": actor_loss.item(), "alpha": self.log_alpha.exp().item(), "entropy": -logp.mean().item()}
        return info

    def state_dict(self):
        return {
            "encoder": self.encoder.state_dict(), "target_encoder": self.target_encoder.state_dict(),
            "actor": self.actor.state_dict(), "q": self.q.state_dict(), "target_q": self.target_q.state_dict(),
            "log_alpha": self.log_alpha.detach().cpu(), "opt_q": self.opt_q.state_dict(), "opt_enc": self.opt_enc.state_dict(),
            "opt_actor": self.opt_actor.state_dict(), "opt_alpha": self.opt_alpha.state_dict(), "updates": self.updates,
        }

    def load_state_dict(self, st):
        for k in ["encoder", "target_encoder", "actor", "q", "target_q"]:
            getattr(self, k).load_state_dict(st[k])
        with torch.no_grad():
            self.log_alpha.copy_(st["log_alpha"].to(self.device))
        for k in ["opt_q", "opt_enc", "opt_actor", "opt_alpha"]:
            getattr(self, k).load_state_dict(st[k])
        self.updates = int(st["updates"])
