"""python -m train.finetune --init runs/<name>_clone/best.pt --env data/<name> --updates 3000 --out runs/<name>_sac

SMAAC's own algorithm on top of the imitation policy: soft actor-critic over goals with the
afterstate critic (Q of the state and the goal, SMAAC's TwinQ), fine-tuning the actor that
`python -m train.clone` learnt. The actor stays what imitation made it, a choice among the
run's configurations (keep, or one substation's split), so SAC is the discrete form
(Christodoulou 2019): the actor loss is the expectation over the candidates, not a
reparameterised sample. Candidates per state are "keep" and the actor's best `candidates` - 1
changes: the critic is asked about a handful of goals rather than the whole table.

What keeps the fine-tune from undoing the imitation: the critic learns alone for the first
`critic_warmup` updates (from a copy of the actor's encoder), the actor moves at `actor_lr`,
and a KL term (`kl_weight`) holds it near the imitation policy. Exploration samples the
candidates by the actor's probabilities with the margin rule's offset (a change's logit minus
the margin), so a training episode plays what serving would, with the imitation's own doubt.

Training runs on the split's training windows with the serving rules (`--set`, as
`python -m train.export` writes them into model.json); validation on the split's validation
episodes, whole, every `--valid-every` updates and once before the first update. best.pt is in
the imitation run's format: `python -m train.export --ensemble <out>/best.pt` exports it.
"""
import argparse
import copy
import json
import math
import pathlib
import sys
import types

import torch
import torch.nn.functional as F

from .config_policy import VALUE, load_policy
from .export import with_settings
from .loop import COMMON, Trainer
from .model import TwinQ, graph_of, node_rows

# the fine-tune's own settings; the network's come from the imitation checkpoint
FINETUNE = dict(replay=20000, candidates=8, alpha=0.01, kl_weight=1.0, actor_lr=1e-5, critic_lr=3e-4, critic_warmup=500, explore_temperature=1.0)


class ConfigSAC:
    """Discrete SAC over an imitation policy's configurations, with SMAAC's afterstate critic."""

    def __init__(self, policy, n_nodes, goal_dim, cfg, device):
        self.cfg, self.device = cfg, device
        self.actor = policy.to(device)
        self.reference = copy.deepcopy(policy).to(device)
        for p in self.reference.parameters():
            p.requires_grad_(False)
        self.critic_encoder = copy.deepcopy(policy.encoder).to(device)
        for p in self.critic_encoder.parameters():
            p.requires_grad_(True)
        d, h, gate = cfg["width"], cfg["heads"], cfg.get("gate", "gru")
        self.q = TwinQ(d, h, cfg["critic_blocks"], n_nodes, goal_dim, gate).to(device)
        self.target_encoder = copy.deepcopy(self.critic_encoder)
        self.target_q = copy.deepcopy(self.q)
        for p in list(self.target_encoder.parameters()) + list(self.target_q.parameters()):
            p.requires_grad_(False)
        # the entropy weight is fixed: a learnt temperature aims at an entropy, and the
        # imitation policy's is the one to keep
        self.log_alpha = torch.tensor([math.log(cfg["alpha"])], device=device)
        self.opt_q = torch.optim.Adam(list(self.q.parameters()) + list(self.critic_encoder.parameters()), lr=cfg["critic_lr"])
        self.opt_actor = torch.optim.Adam(list(self.actor.encoder.parameters()) + list(self.actor.head.parameters()), lr=cfg["actor_lr"])
        self.updates = 0
        self.adv_scale = 0.0

    # ---------------------------------------------------------------- goals
    def offset_logits(self, net, x, a, t):
        """The configurations' logits with the margin rule folded in (changes minus the margin):
        their argmax is the served choice."""
        logits = net.logits(x, a, t)
        return torch.cat([logits[:, :1], logits[:, 1:] - net.margin], dim=1)

    def candidates(self, logits):
        """Per state: keep (0) and the `candidates` - 1 changes with the highest logits."""
        m = min(int(self.cfg["candidates"]), logits.shape[1])
        top = logits[:, 1:].topk(m - 1, dim=1).indices + 1
        return torch.cat([torch.zeros_like(top[:, :1]), top], dim=1)

    def goals(self, k, t):
        """The goal vectors of configurations k (B, M) from topologies t (B, N): B, M, G."""
        table, nodes = self.actor.table, self.actor.nodes
        current = torch.where(t[:, nodes] > 0.5, VALUE, -VALUE).unsqueeze(1)
        cfg = table[k]
        return torch.where(cfg != 0, cfg * VALUE, current)

    def critic_h(self, encoder, x, a):
        bias = graph_of(a, None)
        return encoder(node_rows(x, bias), bias), bias

    @torch.no_grad()
    def act(self, state, deterministic):
        x, a, t = (torch.from_numpy(s).float().unsqueeze(0).to(self.device) for s in state)
        if deterministic:
            return self.actor(x, a, t).squeeze(0).cpu().numpy()
        logits = self.offset_logits(self.actor, x, a, t)
        k = self.candidates(logits)
        p = F.softmax(logits.gather(1, k) / self.cfg["explore_temperature"], dim=1)
        pick = k.gather(1, torch.multinomial(p, 1))
        return self.goals(pick, t)[:, 0].squeeze(0).cpu().numpy()

    # ---------------------------------------------------------------- learning
    def update(self, replay):
        cfg = self.cfg
        x, a, t, g, r, x2, a2, t2, d, _e = replay.sample(cfg["batch"], self.device)
        gamma, alpha = cfg["gamma"], self.log_alpha.exp()
        with torch.no_grad():
            logits2 = self.offset_logits(self.actor, x2, a2, t2)
            k2 = self.candidates(logits2)
            logp2 = F.log_softmax(logits2.gather(1, k2), dim=1)
            h2, b2 = self.critic_h(self.target_encoder, x2, a2)
            q2 = self.target_q.min_values(h2, self.goals(k2, t2), b2)
            y = r + (1.0 - d) * gamma * (logp2.exp() * (q2 - alpha * logp2)).sum(1, keepdim=True)
        h, b = self.critic_h(self.critic_encoder, x, a)
        q1, q2_ = self.q(h, g, b)
        q_loss = F.mse_loss(q1, y) + F.mse_loss(q2_, y)
        self.opt_q.zero_grad()
        q_loss.backward()
        self.opt_q.step()
        self.updates += 1
        info = {"q1": q1.mean().item(), "q_loss": q_loss.item(), "alpha": alpha.item()}
        if self.updates > cfg["critic_warmup"] and self.updates % cfg["actor_delay"] == 0:
            logits = self.offset_logits(self.actor, x, a, t)
            k = self.candidates(logits.detach())
            logp = F.log_softmax(logits.gather(1, k), dim=1)
            with torch.no_grad():
                hq, bq = self.critic_h(self.critic_encoder, x, a)
                qk = self.q.min_values(hq, self.goals(k, t), bq)
                ref = F.log_softmax(self.offset_logits(self.reference, x, a, t).gather(1, k), dim=1)
            p = logp.exp()
            # the critic's values span hundreds (a semi-MDP return of summed rewards) while the
            # KL and entropy terms are of order 1: the actor sees each candidate's advantage over
            # the policy's mean, in units of its running mean size (at least 1)
            adv = qk - (p.detach() * qk).sum(1, keepdim=True)
            self.adv_scale = 0.99 * self.adv_scale + 0.01 * adv.abs().mean().item()
            adv = adv / max(1.0, self.adv_scale)
            sac = (p * (alpha * logp - adv)).sum(1).mean()
            kl = (p * (logp - ref)).sum(1).mean()
            actor_loss = sac + cfg["kl_weight"] * kl
            self.opt_actor.zero_grad()
            actor_loss.backward()
            self.opt_actor.step()
            info |= {"actor_loss": actor_loss.item(), "entropy": -(p * logp).sum(1).mean().item(), "kl": kl.item(), "adv_scale": self.adv_scale}
        tau = cfg["tau"]
        with torch.no_grad():
            for tp, p in zip(list(self.target_q.parameters()) + list(self.target_encoder.parameters()),
                             list(self.q.parameters()) + list(self.critic_encoder.parameters()), strict=False):
                tp.mul_(1 - tau).add_(tau * p)
        return info

    def state_dict(self):
        return {"actor": self.actor.state_dict(), "critic_encoder": self.critic_encoder.state_dict(), "q": self.q.state_dict(),
                "target_encoder": self.target_encoder.state_dict(), "target_q": self.target_q.state_dict(),
                "opt_q": self.opt_q.state_dict(), "opt_actor": self.opt_actor.state_dict(), "updates": self.updates,
                "adv_scale": self.adv_scale}

    def load_state_dict(self, st):
        for k in ["actor", "critic_encoder", "q", "target_encoder", "target_q", "opt_q", "opt_actor"]:
            getattr(self, k).load_state_dict(st[k])
        self.updates = int(st["updates"])
        self.adv_scale = float(st.get("adv_scale", 0.0))


class FinetuneTrainer(Trainer):
    """The SAC loop of train/loop.py with the imitation policy as the actor."""

    def __init__(self, args):
        self.policy, self.init = load_policy(args.init)
        overrides = json.loads(args.config or "{}")
        args.config = json.dumps(self.init["cfg"] | COMMON | FINETUNE | overrides)
        super().__init__(args)
        if self.state is not None and overrides:
            # a resumed run goes on with the settings given now (the rates included: the
            # optimisers' saved ones are replaced)
            self.cfg.update(overrides)
            for opt, key in ((self.agent.opt_actor, "actor_lr"), (self.agent.opt_q, "critic_lr")):
                for group in opt.param_groups:
                    group["lr"] = self.cfg[key]
            (self.out / "config.json").write_text(json.dumps({"env": self.name, "cfg": self.cfg, "args": vars(args), "resumed_with": overrides}, indent=2, default=str))
            print(f"resumed with {overrides}")

    def initial_meta(self):
        return with_settings(self.init["meta"], self.args.settings, self.args.init)

    def make_agent(self):
        return ConfigSAC(self.policy, self.n, self.g, self.cfg, self.device)

    def save_best(self, score, survival):
        """best.pt in the imitation run's format, with the actor's weights now (and the
        imitation checkpoint's normalisation: the serving settings are written at export)."""
        torch.save(self.init | {"encoder": self.agent.actor.encoder.state_dict(), "head": self.agent.actor.head.state_dict(),
                                "valid_score": score, "valid_survival": survival, "sac_updates": self.agent.updates,
                                "env_steps": int(self.init["env_steps"]) + int(self.counters["env_steps"]),
                                "finetune": {"init": str(self.args.init), "settings": self.args.settings, "cfg": self.cfg}},
                   self.out / "best.pt")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m train.finetune", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--init", required=True, help="the imitation checkpoint (python -m train.clone's best.pt or last.pt)")
    ap.add_argument("--env", required=True, help="Grid2Op env folder whose split trains and validates")
    ap.add_argument("--out", required=True, help="run folder (logs, best.pt, checkpoint.pt)")
    ap.add_argument("--updates", type=int, default=3000, help="SAC updates (one per goal transition)")
    ap.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE",
                    help="a serving setting the training simulator uses, as train.export --set writes it (repeatable)")
    ap.add_argument("--config", help="JSON overriding the fine-tune's settings: " + json.dumps(FINETUNE))
    ap.add_argument("--workers", type=int, default=1, help="training episodes played at once (threads)")
    ap.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    ap.add_argument("--valid-every", type=int, default=500)
    ap.add_argument("--checkpoint-every", type=int, default=250)
    ap.add_argument("--learn-start", type=int, default=256, help="transitions collected before the first update")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--resume", action="store_true", help="continue from <out>/checkpoint.pt (--config then changes the saved settings)")
    args = ap.parse_args(argv)
    # what train/loop.py's Trainer reads beyond these
    args = types.SimpleNamespace(**vars(args), device="cpu", param=None, reconnection="any", recovery_rho=None, demo_prob=0.0,
                                 ray=None, save_replay=False)
    trainer = FinetuneTrainer(args)
    if not (pathlib.Path(args.out) / "valid_log.csv").exists():
        trainer.validate()  # the imitation policy itself, under this evaluation: the row to beat
    trainer.train()
    print(json.dumps(trainer.counters, default=str))


if __name__ == "__main__":
    sys.exit(main())
