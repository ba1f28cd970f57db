"""The SMAAC training loop: semi-MDP transitions from one goal to the next (rewards summed,
terminal only on a game over), one SAC update per transition, validation every N updates
with the best checkpoint kept, resumable checkpoints, CSV + TensorBoard logs."""
import csv
import json
import math
import pathlib
import random
import subprocess
import time

import gridagent_py
import numpy as np
import torch

from .data import ROOT, References, env_name, fitted_meta, split_of, to_state
from .priority import WindowPriority
from .sac import SMAAC, Replay

# grids without a preset of their own (e.g. l2rpn_neurips_2020_track1)
FALLBACK = dict(width=32, heads=4, enc_blocks=2, actor_blocks=1, critic_blocks=1, gate="gru", batch=128)
DEFAULTS = {
    # official SMAAC: width 128, 8 heads, 6 + 3 + 1 blocks, GRU gates, batch 128; the
    # per-grid presets below are what 2 CPU cores afford (see the model cards)
    "rte_case5_example": dict(width=64, heads=4, enc_blocks=3, actor_blocks=2, critic_blocks=1, gate="gru", batch=128),
    # case14: at the official lr 5e-5 the deterministic goal never left the current topology in
    # the hour this machine affords (three runs); 3e-4 learnt (models/l2rpn_case14_sandbox/README.md)
    "l2rpn_case14_sandbox": FALLBACK | dict(lr=3e-4, mu_bias_init=-0.5),
    "l2rpn_wcci_2020": FALLBACK | dict(gate="residual", batch=64),
}
# the generated scenario sets (data/*_generated) are the same grids: the same presets, with
# training windows drawn with priority to those the policy loses early (train/priority.py)
DEFAULTS |= {f"{name}_generated": preset | dict(priority_sampling=True) for name, preset in list(DEFAULTS.items())}
# the whole-year WCCI set (data/l2rpn_wcci_2020_year): the same grid, the same preset
DEFAULTS["l2rpn_wcci_2020_year"] = DEFAULTS["l2rpn_wcci_2020_generated"]
COMMON = dict(lr=5e-5, gamma=0.995, tau=1e-3, actor_delay=2, init_log_alpha=-3.0, target_entropy_scale=-3.0,
              replay=50000, reward_clip=(-2.0, 10.0), mu_bias_init=-1.0, log_std_bias_init=-0.5,
              # weight of the Q-filtered behaviour cloning term (only with --demo-prob)
              bc_weight=1.0,
              # draw training windows by how early the policy loses them (train/priority.py)
              priority_sampling=False)


def git_commit():
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
    except Exception:
        return "unknown"


class Rollout:
    """One episode being played: its simulator, the goal transition in progress (state, goal,
    summed reward), and the episode's totals."""

    def __init__(self, trainer, sim, ep):
        self.t, self.sim, self.ep = trainer, sim, ep
        self.s = to_state(sim.reset(ep["scenario"], seed=ep["seed"], start=ep["start"], max_steps=ep["max_steps"], stress=ep["stress"]),
                          trainer.n, trainer.f)
        self.pending = None
        self.total, self.infos, self.done = 0.0, [], False
        self.first, self.demo = True, False

    def goal(self, deterministic):
        """The policy's goal; when learning, the demonstrator's with probability --demo-prob."""
        first, self.first, self.demo = self.first, False, False
        if not deterministic:
            demo = self.t.demo_goal(self.sim, self.ep, first)
            if demo is not None:
                self.demo = True
                return demo
        return self.t.agent.act(self.s, deterministic)

    def advance(self, goal):
        """The simulator's part (Rust, without the GIL: safe to run in a worker thread)."""
        return self.sim.advance(goal.astype(np.float32).tolist())

    def record(self, goal, result, learn):
        """Semi-MDP bookkeeping: a transition runs from one accepted goal to the next."""
        t = self.t
        lo, hi = t.cfg["reward_clip"]
        raw, reward, done, died, _steps, accepted = result
        self.total += reward
        nxt = to_state(raw, t.n, t.f) if raw is not None else None
        if accepted or self.pending is None:
            if self.pending is not None and learn:
                t.store(self.pending, self.s, False, lo, hi, self.infos)
            self.pending = [self.s, goal, reward, self.demo]
        else:
            self.pending[2] += reward
        if done:
            if learn:
                final = nxt if nxt is not None else to_state(self.sim.current_state(), t.n, t.f)
                t.store(self.pending, final, died, lo, hi, self.infos)
            self.done = True
        else:
            self.s = nxt


class Trainer:
    def __init__(self, args):
        self.args = args
        self.env_dir = str(pathlib.Path(args.env).resolve())
        self.name = env_name(self.env_dir)
        self.split = split_of(self.env_dir)
        self.out = pathlib.Path(args.out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.device = torch.device(args.device)
        torch.set_num_threads(args.threads)
        self.rng = np.random.default_rng(args.seed)
        random.seed(args.seed)
        torch.manual_seed(args.seed)
        self.cfg = COMMON | DEFAULTS.get(self.name, FALLBACK) | json.loads(args.config or "{}")
        self.params = args.param or None
        ckpt = self.out / "checkpoint.pt"
        if args.resume and ckpt.exists():
            self.state = torch.load(ckpt, map_location=self.device, weights_only=False)
            self.meta = self.state["meta"]
            self.cfg = self.state["cfg"]
        else:
            self.state = None
            self.meta = self.initial_meta()
        self.sim = gridagent_py.SmaacSim(self.env_dir, json.dumps(self.meta), self.params)
        # validation runs in the middle of training episodes: its own simulator
        self.eval_sim = gridagent_py.SmaacSim(self.env_dir, json.dumps(self.meta), self.params)
        self.n, self.f, self.g = self.sim.shapes
        self.agent = self.make_agent()
        self.replay = Replay(int(self.cfg["replay"]), self.n, self.f, self.g, args.seed)
        self.counters = {"env_steps": 0, "episodes": 0, "transitions": 0, "demonstrations": 0, "best_score": -math.inf, "wall_s": 0.0}
        if self.state is not None:
            self.agent.load_state_dict(self.state["agent"])
            self.counters = self.state["counters"]
            if "replay" in self.state:
                self.replay.load_state_dict(self.state["replay"])
            self.rng.bit_generator.state = self.state["rng"]
            torch.set_rng_state(self.state["torch_rng"])
            print(f"resumed at update {self.agent.updates} ({len(self.replay)} transitions in replay)")
        tr = self.split["train"]
        self.windows = WindowPriority(tr["scenarios"], tr["starts"]) if self.cfg.get("priority_sampling") else None
        if self.windows is not None and self.state is not None and "windows" in self.state:
            self.windows.load_state_dict(self.state["windows"])
        (self.out / "config.json").write_text(json.dumps({"env": self.name, "cfg": self.cfg, "args": vars(args)}, indent=2, default=str))
        self.log_path = self.out / "train_log.csv"
        self.valid_path = self.out / "valid_log.csv"
        self.tb = None
        try:
            from torch.utils.tensorboard import SummaryWriter
            self.tb = SummaryWriter(str(self.out / "tb"))
        except Exception:
            pass
        self.reference = References(self.env_dir, self.params)
        self.demos = {}
        # the consistent demonstrator: one goal for every window, chosen before training
        self.demo_prob = getattr(args, "demo_prob", 0.0) or 0.0
        self.fixed_demo = None
        if self.demo_prob > 0 and self.cfg.get("demo_fixed"):
            if self.state is not None and "fixed_demo" in self.state:
                self.fixed_demo = self.state["fixed_demo"]
            else:
                from .demo import consistent_goal
                self.fixed_demo, report = consistent_goal(self.sim, self.split, self.reference)
                (self.out / "demo.json").write_text(json.dumps({"goal": self.fixed_demo} | report, indent=2))

    def initial_meta(self):
        """model.json of a fresh run: the normalisation fitted on do-nothing observations."""
        args = self.args
        meta, n = fitted_meta(self.env_dir, self.split, self.rng, self.params, args.reconnection, args.recovery_rho)
        print(f"normalisation fitted on {n} do-nothing observations")
        return meta

    def make_agent(self):
        return SMAAC(self.n, self.f, self.g, self.cfg, self.device)

    def save_best(self, score, survival):
        torch.save({"agent": self.agent.state_dict(), "meta": self.meta, "cfg": self.cfg, "updates": self.agent.updates,
                    "valid_score": score, "valid_survival": survival}, self.out / "best.pt")

    # ------------------------------------------------------------------ episodes
    def sample_train_episode(self):
        tr = self.split["train"]
        if self.windows is not None:
            scenario, start = self.windows.sample(self.rng)
        else:
            scenario, start = tr["scenarios"][self.rng.integers(len(tr["scenarios"]))], int(tr["starts"][self.rng.integers(len(tr["starts"]))])
        return dict(
            scenario=scenario,
            start=start,
            max_steps=int(tr["max_steps"]),
            stress=float(tr["stress"][self.rng.integers(len(tr["stress"]))]),
            seed=int(self.rng.integers(1 << 30)) if tr.get("random_seed") else 0,
        )

    def demo_goal(self, sim, ep, first):
        """With probability --demo-prob, the demonstrator's goal (`SmaacSim.demonstrator_goal`): the
        cheapest safe one-substation change that, kept to the end of the training window with
        the reconnection rule, does better than the rule alone (it looks ahead on the training
        episode itself; serving never does). First states are cached per window, the
        maintenance seed aside. When no change does better: None, or with `demo_keep` in the
        config the current topology (the demonstrator then also shows when not to act). With
        `demo_fixed`, the one goal `train/demo.py` chose for all training windows instead."""
        if self.demo_prob <= 0 or self.rng.random() >= self.demo_prob:
            return None
        if self.cfg.get("demo_fixed"):
            # `demo_fixed`: the consistent demonstrator's goal (train/demo.py) at every decision
            return None if self.fixed_demo is None else np.asarray(self.fixed_demo, np.float32)
        if self.cfg.get("demonstrator") == "search":
            # DAgger-style: what `greedy` would play in the state the policy reached
            found = sim.search_goal(keep=bool(self.cfg.get("demo_keep", True)))
            return None if found is None else np.asarray(found, np.float32)
        horizon = max(1, sim.max_steps() - sim.steps_played())
        if not first and self.cfg.get("demo_horizon"):
            # later decisions (hazards) are not cached: a shorter lookahead keeps them cheap
            horizon = min(horizon, int(self.cfg["demo_horizon"]))
        key = (ep["scenario"], ep["start"], ep["stress"]) if first else None
        if key is None or key not in self.demos:
            found = sim.demonstrator_goal(horizon=horizon, keep=bool(self.cfg.get("demo_keep", False)))
            goal = None if found is None else np.asarray(found[0], np.float32)
            if key is None:
                return goal
            self.demos[key] = goal
        return self.demos[key]

    def run_episode(self, ep, deterministic, learn, sim=None):
        """Play one episode; when learning, store its transitions and update."""
        r = Rollout(self, sim or self.sim, ep)
        while not r.done:
            goal = r.goal(deterministic)
            r.record(goal, r.advance(goal), learn)
        return r.total, r.sim.steps_played(), r.sim.max_steps(), r.infos

    def store(self, pending, next_state, died, lo, hi, infos):
        s, g, r, demo = pending
        self.replay.add(s, g, float(np.clip(r, lo, hi)), next_state, died, demo)
        self.counters["demonstrations"] = self.counters.get("demonstrations", 0) + int(demo)  # older checkpoints lack it
        self.counters["transitions"] += 1
        if len(self.replay) >= self.args.learn_start and self.agent.updates < self.args.updates:
            infos.append(self.agent.update(self.replay))
            if self.agent.updates % self.args.valid_every == 0:
                self.validate()
            if self.agent.updates % self.args.checkpoint_every == 0:
                self.checkpoint()

    # ------------------------------------------------------------------ validation

    def evaluate(self, episodes):
        scores, steps = [], []
        for ep in episodes:
            ep = {"seed": 0, "stress": 1.0} | ep
            _, played, max_steps, _ = self.run_episode(ep, deterministic=True, learn=False, sim=self.eval_sim)
            scores.append(gridagent_py.l2rpn_score(self.reference(ep), self.eval_sim.episode_costs_json()))
            steps.append(played / max_steps)
        return float(np.mean(scores)), float(np.mean(steps)), scores

    def validate(self):
        score, survival, scores = self.evaluate(self.split["valid"])
        row = {"update": self.agent.updates, "env_steps": self.counters["env_steps"], "score": score, "survival": survival,
               "scores": " ".join(f"{s:.2f}" for s in scores), "alpha": self.agent.log_alpha.exp().item()}
        new = not self.valid_path.exists()
        with open(self.valid_path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(row))
            if new:
                w.writeheader()
            w.writerow(row)
        if self.tb:
            self.tb.add_scalar("valid/score", score, self.agent.updates)
            self.tb.add_scalar("valid/survival", survival, self.agent.updates)
        if score > self.counters["best_score"]:
            self.counters["best_score"] = score
            self.save_best(score, survival)
        print(f"[valid] update {self.agent.updates}: score {score:.2f}, survival {survival:.3f} (best {self.counters['best_score']:.2f})", flush=True)

    def checkpoint(self):
        st = {"agent": self.agent.state_dict(), "meta": self.meta, "cfg": self.cfg, "counters": self.counters,
              "rng": self.rng.bit_generator.state, "torch_rng": torch.get_rng_state(), "fixed_demo": self.fixed_demo}
        if self.args.save_replay:
            st["replay"] = self.replay.state_dict()
        if self.windows is not None:
            st["windows"] = self.windows.state_dict()
        tmp = self.out / "checkpoint.pt.tmp"
        torch.save(st, tmp)
        tmp.replace(self.out / "checkpoint.pt")

    # ------------------------------------------------------------------ rollouts
    def finished(self, ep, played, max_steps):
        """A training episode ended: its window's priority follows how early it was lost."""
        if self.windows is not None:
            self.windows.record(ep["scenario"], ep["start"], played, max_steps)

    def sequential_episodes(self):
        """One training episode after the other; yields (steps, max steps, reward, update infos)."""
        while self.agent.updates < self.args.updates:
            ep = self.sample_train_episode()
            total, played, max_steps, infos = self.run_episode(ep, deterministic=False, learn=True)
            self.finished(ep, played, max_steps)
            yield played, max_steps, total, infos

    def parallel_episodes(self, workers):
        """`workers` episodes at once: the goals are chosen here, then every simulator plays
        its goal in a thread of its own (the Rust simulator releases the GIL), and the
        transitions are stored and learnt from here, in order."""
        from concurrent.futures import ThreadPoolExecutor
        if getattr(self.args, "ray", None):
            # every rollout on a Ray actor; the learner's own simulators stay here (validation)
            from .ray_workers import connect, ray_sims
            nodes = connect(self.args.ray)
            sims = ray_sims(workers, self.env_dir, json.dumps(self.meta), self.params)
            print(f"{workers} rollout workers as Ray actors on {nodes} node(s)", flush=True)
        else:
            sims = [self.sim] + [gridagent_py.SmaacSim(self.env_dir, json.dumps(self.meta), self.params) for _ in range(workers - 1)]
        with ThreadPoolExecutor(workers) as pool:
            slots = [Rollout(self, sim, self.sample_train_episode()) for sim in sims]
            while self.agent.updates < self.args.updates:
                goals = [r.goal(False) for r in slots]
                results = list(pool.map(lambda rg: rg[0].advance(rg[1]), zip(slots, goals, strict=False)))
                for k, (r, goal, res) in enumerate(zip(slots, goals, results, strict=False)):
                    r.record(goal, res, learn=True)
                    if r.done:
                        self.finished(r.ep, r.sim.steps_played(), r.sim.max_steps())
                        yield r.sim.steps_played(), r.sim.max_steps(), r.total, r.infos
                        if self.agent.updates >= self.args.updates:
                            return
                        slots[k] = Rollout(self, r.sim, self.sample_train_episode())

    # ------------------------------------------------------------------ main loop
    def train(self):
        from tqdm import tqdm
        t0 = time.time() - self.counters["wall_s"]
        bar = tqdm(total=self.args.updates, initial=self.agent.updates, desc=f"{self.name} updates", dynamic_ncols=True, mininterval=5)
        new_log = not self.log_path.exists()
        with open(self.log_path, "a", newline="") as logf:
            fields = ["update", "episode", "env_steps", "steps", "max_steps", "reward", "q1", "q_loss", "actor_loss", "alpha", "entropy", "wall_s"]
            w = csv.DictWriter(logf, fieldnames=fields)
            if new_log:
                w.writeheader()
            workers = max(1, int(getattr(self.args, "workers", 1) or 1))
            episodes = self.parallel_episodes(workers) if workers > 1 or getattr(self.args, "ray", None) else self.sequential_episodes()
            for played, max_steps, total, infos in episodes:
                self.counters["env_steps"] += played
                self.counters["episodes"] += 1
                self.counters["wall_s"] = time.time() - t0
                last = infos[-1] if infos else {}
                row = {"update": self.agent.updates, "episode": self.counters["episodes"], "env_steps": self.counters["env_steps"],
                       "steps": played, "max_steps": max_steps, "reward": round(total, 4), "q1": last.get("q1", ""),
                       "q_loss": last.get("q_loss", ""), "actor_loss": last.get("actor_loss", ""), "alpha": last.get("alpha", ""),
                       "entropy": last.get("entropy", ""), "wall_s": round(self.counters["wall_s"], 1)}
                w.writerow(row)
                logf.flush()
                if self.tb:
                    self.tb.add_scalar("train/survival", played / max_steps, self.agent.updates)
                    self.tb.add_scalar("train/reward", total, self.agent.updates)
                    if self.windows is not None:
                        self.tb.add_scalar("train/window_priority", self.windows.summary()[0], self.agent.updates)
                bar.update(self.agent.updates - bar.n)
                bar.set_postfix(ep=self.counters["episodes"], surv=f"{played}/{max_steps}", best=f"{self.counters['best_score']:.1f}")
        bar.close()
        if not (self.out / "best.pt").exists():
            self.validate()
        self.checkpoint()
        # what a caller reads (a script, a test): a file, not the last line of a stdout that
        # Ray's worker logs may still be writing to
        (self.out / "counters.json").write_text(json.dumps(self.counters, default=str))
        print(f"done: {self.agent.updates} updates, {self.counters['env_steps']} env steps, {self.counters['episodes']} episodes, "
              f"{self.counters['wall_s'] / 60:.1f} min; best validation score {self.counters['best_score']:.2f}")
        return self.out / "best.pt"
