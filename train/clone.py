"""python -m train.clone --env data/l2rpn_wcci_2020_generated --rounds 4 --out runs/wcci_clone

Beyond the paper: the goal policy learnt by imitation (DAgger, Ross et al. 2011) of the search
expert instead of by SAC. At every state where SMAAC's rules ask for a goal (hazard, or the
first step), the expert (`SmaacSim.search_outcomes`: every split of the goal space's 11
substations simulated one step ahead on the observation as a served agent sees it, what
`greedy` searches) labels the state; round 0 plays the expert's choice, later rounds the
policy's own (with probability 1 - beta**round), so that the policy is taught on the states it
reaches.

What the policy picks: one *configuration*: keep the current topology, or set one controllable
substation to one of its candidate splits (the table grows as candidates are met). A regression
of the goal vector would average different one-substation changes into a goal that splits many
substations at once (what the consistent demonstrator of train/demo.py had to work around).
The target is soft: every candidate the expert simulated, weighted by exp(-(max rho - best max
rho) / temperature), "keep" weighted by doing nothing's max rho. Many splits relieve the same
overload about as well; a one-hot target on the expert's argmin would teach noise between them.
The exported graph composes the goal from the chosen configuration and the topology input
(ArgMax, Gather, Where): serving sees the usual (features, adjacency, topology) -> goal policy,
and CAPA, reconnection and the hazard rules stay the agent's.

Training windows are those of train/splits.json (maintenance drawn at random); the policy is
chosen on the validation scenarios only (whole episodes, the split's seeds); the test split is
never read. Each round's rollouts, fit and validation are logged in <out>/clone_log.csv.
"""
import argparse
import csv
import json
import os
import pathlib
import time
from concurrent.futures import ThreadPoolExecutor

import gridagent_py
import numpy as np
import torch
import torch.nn.functional as F

# the policy's own classes live in config_policy; ConfigEnsemble is re-exported for callers of this module
from .config_policy import VALUE, ConfigEnsemble, ConfigHead, ConfigPolicy, load_policy  # noqa: F401
from .data import References, env_name, fitted_meta, split_of, to_state
from .loop import DEFAULTS, FALLBACK
from .model import Encoder, mask_bias


class Configs:
    """The configuration table: row 0 keeps the topology; the others are (substation, buses)
    pairs as the expert chose them, in the order first seen."""

    def __init__(self, goal_nodes):
        self.sub_of = np.array([s for _n, s in goal_nodes])
        self.nodes = [n for n, _s in goal_nodes]
        self.index = {None: 0}
        self.rows = [np.zeros(len(goal_nodes), np.float32)]

    def class_of(self, current, target):
        """The configuration that turns goal `current` into goal `target` (None when the
        target changes more than one substation)."""
        diff = np.sign(current) != np.sign(target)
        if not diff.any():
            return 0
        subs = np.unique(self.sub_of[diff])
        if len(subs) > 1:
            return None
        entries = self.sub_of == subs[0]
        return self.add(int(subs[0]), np.sign(target[entries]).astype(int))

    def add(self, sub, buses):
        """The index of configuration (substation `sub`, its entries at `buses`: +1 / -1),
        a new row at the end when it is not in the table yet."""
        key = (int(sub), tuple(int(b) for b in buses))
        if key not in self.index:
            row = np.zeros(len(self.sub_of), np.float32)
            row[self.sub_of == key[0]] = key[1]
            self.index[key] = len(self.rows)
            self.rows.append(row)
        return self.index[key]

    def goal(self, k, current):
        """Goal vector of configuration `k` from goal `current` (what ConfigPolicy composes)."""
        row = self.rows[k]
        return np.where(row != 0, row * VALUE, current).astype(np.float32)

    def __len__(self):
        return len(self.rows)

    def table(self):
        return np.stack(self.rows)

    def state_dict(self):
        return {"keys": [k for k, _ in sorted(self.index.items(), key=lambda kv: kv[1]) if k is not None]}

    def load_state_dict(self, state):
        """The table of a checkpoint, rows in the same order (what the head's logits index)."""
        for sub, buses in state["keys"]:
            self.add(sub, buses)


class Samples:
    """Labelled states, compact (features float16, adjacency as packed bits), each with the
    configurations the expert simulated and their max rho."""

    def __init__(self, n):
        self.n = n
        self.x, self.a, self.t, self.k, self.rho, self.round = [], [], [], [], [], []

    def add(self, state, classes, rhos, rnd):
        x, a, t = state
        self.x.append(x.astype(np.float16))
        self.a.append(np.packbits(a.reshape(-1) > 0))
        self.t.append(t.astype(np.int8))
        self.k.append(np.asarray(classes, np.int32))
        self.rho.append(np.asarray(rhos, np.float32))
        self.round.append(rnd)

    def __len__(self):
        return len(self.k)

    def save(self, path):
        """All labelled states in one compressed file (what --resume reads back): the ragged
        (classes, max rho) lists concatenated with their lengths; adjacencies, which repeat
        from state to state, stored once each."""
        adj, a_index = np.unique(np.stack(self.a), axis=0, return_inverse=True) if self.a else (np.zeros((0, 0), np.uint8), np.zeros(0, np.int64))
        np.savez_compressed(path, n=self.n, x=np.stack(self.x) if self.x else np.zeros(0, np.float16), adjacency=adj, a_index=a_index.reshape(-1),
                            t=np.stack(self.t) if self.t else np.zeros(0, np.int8), lengths=np.asarray([len(k) for k in self.k], np.int64),
                            k=np.concatenate(self.k) if self.k else np.zeros(0, np.int32), rho=np.concatenate(self.rho) if self.rho else np.zeros(0, np.float32),
                            round=np.asarray(self.round, np.int64))

    @classmethod
    def load(cls, path):
        with np.load(path) as f:
            z = {k: f[k] for k in f.files}  # an NpzFile decompresses an array at every access: once each
        s = cls(int(z["n"]))
        ends = np.cumsum(z["lengths"])
        starts = ends - z["lengths"]
        s.x = list(z["x"])
        s.a = [z["adjacency"][i] for i in z["a_index"]]
        s.t = list(z["t"])
        s.k = [z["k"][b:e] for b, e in zip(starts, ends, strict=False)]
        s.rho = [z["rho"][b:e] for b, e in zip(starts, ends, strict=False)]
        s.round = [int(r) for r in z["round"]]
        return s

    def target(self, i, n_classes, temperature):
        """Soft target of sample i: exp(-(rho - best) / temperature) over what was simulated."""
        p = np.zeros(n_classes, np.float32)
        rho = self.rho[i]
        ok = np.isfinite(rho)
        if not ok.any():
            p[0] = 1.0
            return p
        w = np.exp(-(rho[ok] - rho[ok].min()) / temperature)
        np.add.at(p, self.k[i][ok], w)
        return p / p.sum()

    def regret(self, i, k):
        """Simulated max rho of configuration k minus the best, at sample i (None when k was
        not simulated there: a split not legal in that state)."""
        hit = self.k[i] == k
        if not hit.any():
            return None
        rho = self.rho[i]
        return float(rho[hit].min() - rho[np.isfinite(rho)].min()) if np.isfinite(rho).any() else 0.0

    def batch(self, idx, n_classes, temperature):
        nn2 = self.n * self.n
        x = torch.from_numpy(np.stack([self.x[i] for i in idx]).astype(np.float32))
        a = torch.from_numpy(np.unpackbits(np.stack([self.a[i] for i in idx]), axis=1)[:, :nn2].reshape(len(idx), self.n, self.n).astype(np.float32))
        t = torch.from_numpy(np.stack([self.t[i] for i in idx]).astype(np.float32))
        y = torch.from_numpy(np.stack([self.target(i, n_classes, temperature) for i in idx]))
        return x, a, t, y


class Cloner:
    def __init__(self, args):
        self.args = args
        self.env_dir = str(pathlib.Path(args.env).resolve())
        self.name = env_name(self.env_dir)
        self.split = split_of(self.env_dir)
        self.out = pathlib.Path(args.out)
        self.out.mkdir(parents=True, exist_ok=True)
        torch.set_num_threads(args.threads)
        torch.manual_seed(args.seed)
        self.rng = np.random.default_rng(args.seed)
        resumed = torch.load(args.resume, map_location="cpu", weights_only=False) if getattr(args, "resume", None) else None
        if resumed is None:
            self.cfg = FALLBACK | DEFAULTS.get(self.name, {}) | json.loads(args.config or "{}")
            self.meta, n = fitted_meta(self.env_dir, self.split, self.rng, maintenance_horizon=args.maintenance_horizon)
            print(f"normalisation fitted on {n} do-nothing observations")
        else:
            # the network and its normalisation are the checkpoint's: the run goes on, it does not restart
            self.cfg, self.meta = resumed["cfg"], resumed["meta"]
        self.sims = [gridagent_py.SmaacSim(self.env_dir, json.dumps(self.meta)) for _ in range(max(1, args.workers))]
        self.n, self.f, self.g = self.sims[0].shapes
        self.configs = Configs(self.sims[0].goal_nodes)
        c = self.cfg
        self.encoder = Encoder(self.f, c["width"], c["heads"], c["enc_blocks"], c["gate"])
        self.head = ConfigHead(c["width"], c["heads"], c["actor_blocks"], self.n, 1, c["gate"])
        self.data = Samples(self.n)
        self.reference = References(self.env_dir)
        self.best = -np.inf
        self.start_round, self.env_steps, self.wall_before = 0, 0, 0.0
        self.log_path = self.out / "clone_log.csv"
        if resumed is not None:
            self.restore(resumed, pathlib.Path(args.resume))
        config = self.out / "config.json"
        settings = {"env": self.name, "cfg": self.cfg, "args": vars(args)}
        if resumed is not None and config.exists():
            # the run's first settings stay; each resume is appended
            first = json.loads(config.read_text())
            settings = first | {"resumes": first.get("resumes", []) + [vars(args)]}
        config.write_text(json.dumps(settings, indent=2))

    def restore(self, ck, path):
        """Go on from a checkpoint: its weights, configuration table, generators and round;
        its labelled states from samples.npz beside it (without the file, e.g. a checkpoint
        kept alone, DAgger goes on with the states of the rounds played from here)."""
        self.configs.load_state_dict(ck["configs"])
        np.testing.assert_array_equal(self.configs.table(), np.asarray(ck["table"]), err_msg=f"{path}: configuration table")
        self.head.grow(len(self.configs))
        self.encoder.load_state_dict(ck["encoder"])
        self.head.load_state_dict(ck["head"])
        self.start_round = int(ck["round"]) + 1
        self.env_steps = int(ck.get("env_steps", 0))
        self.best = float(ck.get("best", ck.get("valid_score", -np.inf)))
        rows = []
        if self.log_path.exists():
            with open(self.log_path, newline="") as f:
                rows = list(csv.DictReader(f))
        kept = [r for r in rows if int(r["round"]) <= int(ck["round"])]
        self.wall_before = float(ck.get("wall_s", 0.0)) or (float(kept[-1]["wall_s"]) if kept else 0.0)
        if "rng" in ck:
            self.rng.bit_generator.state = ck["rng"]
            torch.set_rng_state(ck["torch_rng"])
        else:
            # an older checkpoint without generators: a stream of its own for each resumed round
            self.rng = np.random.default_rng([self.args.seed, self.start_round])
        samples = path.parent / "samples.npz"
        if samples.exists():
            # states are only ever appended: the checkpoint's are the first ck["samples"] (a
            # best.pt of an earlier round sits beside the states of later rounds)
            data = Samples.load(samples)
            want = int(ck.get("samples", len(data)))
            if len(data) < want:
                raise SystemExit(f"{samples}: {len(data)} labelled states, the checkpoint was saved with {want}")
            for name in ("x", "a", "t", "k", "rho", "round"):
                setattr(data, name, getattr(data, name)[:want])
            top = max((int(k.max()) for k in data.k if len(k)), default=0)
            if top >= len(self.configs):
                raise SystemExit(f"{samples}: a state names configuration {top}, the checkpoint's table has {len(self.configs)}")
            self.data = data
        if len(kept) < len(rows) and kept:
            # a resume from an earlier round's best.pt plays the later rounds again: their rows go
            with open(self.log_path, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(kept[0]))
                w.writeheader()
                w.writerows(kept)
        print(f"resumed {path} at round {self.start_round}: {len(self.configs)} configurations, {len(self.data)} labelled states "
              f"{'from ' + str(samples) if samples.exists() else '(no samples.npz: only the new rounds are learnt from)'}, best validation {self.best:.2f}", flush=True)

    def policy(self, margin=0.0):
        return ConfigPolicy(self.encoder, self.head, self.configs.table(), self.configs.nodes, margin)

    # ------------------------------------------------------------------ rollouts
    def windows(self, count):
        tr = self.split["train"]
        # the split's stress margin (loads and productions scaled): drawn last, and only when the
        # split has more than [1.0], so that a split without one draws the windows it drew before
        stress = [float(x) for x in tr.get("stress", [1.0])]
        out = []
        for _ in range(count):
            ep = dict(scenario=tr["scenarios"][self.rng.integers(len(tr["scenarios"]))], start=int(tr["starts"][self.rng.integers(len(tr["starts"]))]),
                      max_steps=int(tr["max_steps"]), stress=1.0, seed=int(self.rng.integers(1 << 30)), draw=float(self.rng.random()))
            if stress != [1.0]:
                ep["stress"] = stress[self.rng.integers(len(stress))]
            out.append(ep)
        return out

    @torch.no_grad()
    def goal_of_policy(self, policy, state):
        x, a, t = (torch.from_numpy(np.ascontiguousarray(s)).float().unsqueeze(0) for s in state)
        return policy(x, a, t).squeeze(0).numpy()

    def label(self, sim):
        """(classes, max rhos) the expert simulated at the current state: "keep" (class 0)
        with doing nothing's, every legal split with its own; and the expert's own choice."""
        baseline, found = sim.search_outcomes(value=VALUE, lookahead=self.args.lookahead)
        current = np.asarray(sim.current_goal(VALUE), np.float32)
        classes, rhos = [0], [baseline]
        for goal, rho in found:
            k = self.configs.class_of(current, np.asarray(goal, np.float32))
            if k is not None:
                classes.append(k)
                rhos.append(rho)
        rhos = np.asarray(rhos, np.float64)
        safe = getattr(self.args, "safe_rho", None)
        if safe is not None and baseline < safe:
            # doing nothing keeps every line below the limit: any change only adds losses (the
            # competition agent's `safe_rho`), so "keep" is the whole target
            return [0], np.asarray([baseline]), self.configs.goal(0, current)
        # the expert plays the lowest max rho when it beats doing nothing beyond the ranking's
        # tolerance (agent::ranking), else keeps the topology
        best = int(np.argmin(rhos))
        choice = classes[best] if np.isfinite(rhos[best]) and rhos[best] < baseline - 1e-4 else 0
        return classes, rhos, self.configs.goal(choice, current)

    def play(self, sim, ep, beta, policy, label):
        """One episode; returns (labelled states, steps played, max steps). With `label`, every
        state that asks for a goal is labelled by the expert; the goal played is the expert's
        with probability `beta` (a per-decision draw from the episode's own generator)."""
        rng = np.random.default_rng(int(ep["draw"] * (1 << 30)))
        s = to_state(sim.reset(ep["scenario"], seed=ep["seed"], start=ep["start"], max_steps=ep["max_steps"], stress=ep["stress"]), self.n, self.f)
        out = []
        while True:
            if label:
                classes, rhos, expert = self.label(sim)
                out.append((s, classes, rhos))
            goal = expert if (label and (policy is None or rng.random() < beta)) else self.goal_of_policy(policy, s)
            raw, _r, done, _died, _steps, _acc = sim.advance(goal.astype(np.float32).tolist())
            if done:
                return out, sim.steps_played(), sim.max_steps()
            s = to_state(raw, self.n, self.f)

    def collect(self, rnd, beta, count):
        policy = None if rnd == 0 else self.policy().eval()
        eps = self.windows(count)
        t0 = time.time()
        with ThreadPoolExecutor(len(self.sims)) as pool:
            chunks = [eps[k::len(self.sims)] for k in range(len(self.sims))]
            results = list(pool.map(lambda kc: [self.play(self.sims[kc[0]], ep, beta, policy, True) for ep in kc[1]], enumerate(chunks)))
        added, steps, survived = 0, 0, []
        for chunk in results:
            for states, played, max_steps in chunk:
                steps += played
                survived.append(played / max_steps)
                for s, classes, rhos in states:
                    self.data.add(s, classes, rhos, rnd)
                    added += 1
        self.head.grow(len(self.configs))
        return {"windows": count, "env_steps": steps, "labelled": added, "train_survival": round(float(np.mean(survived)), 4),
                "collect_s": round(time.time() - t0, 1)}

    # ------------------------------------------------------------------ fit
    def fit(self, updates):
        params = list(self.encoder.parameters()) + list(self.head.parameters())
        opt = torch.optim.Adam(params, lr=self.cfg.get("clone_lr", 1e-3))
        n, k = len(self.data), len(self.configs)
        temp = float(self.cfg.get("clone_temperature", 0.02))
        batch = int(self.cfg.get("batch", 64))
        # hold out 10 % of the states for a fit diagnostic (the choice is made on validation episodes)
        held = self.rng.random(n) < 0.1
        train_idx, held_idx = np.flatnonzero(~held), np.flatnonzero(held)
        t0 = time.time()
        self.encoder.train()
        self.head.train()
        loss_sum = 0.0
        done = 0
        share = getattr(self.args, "hazard_share", None)
        searched = np.asarray([len(self.data.k[i]) > 1 for i in train_idx])
        if share is not None and searched.any() and not searched.all():
            # each batch draws `share` of its states from those where the expert searched (with
            # --safe-rho most labelled states are a calm "keep", which would otherwise swamp them)
            p = np.where(searched, share / searched.sum(), (1.0 - share) / (~searched).sum())
            pool = train_idx.copy()  # p follows this order; train_idx is shuffled below
            batches = lambda: [self.rng.choice(pool, size=batch, p=p) for _ in range(max(1, len(pool) // batch))]  # noqa: E731
        else:
            batches = lambda: [train_idx[b:b + batch] for b in range(0, len(train_idx), batch)]  # noqa: E731
        while done < updates:
            self.rng.shuffle(train_idx)
            loss_sum, seen = 0.0, 0
            for idx in batches():
                if done >= updates:
                    break
                done += 1
                x, a, t, y = self.data.batch(idx, k, temp)
                bias = mask_bias(a)
                logp = F.log_softmax(self.head(self.encoder(x, bias), t, bias), dim=-1)
                loss = -(y * logp).sum(-1).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
                loss_sum += loss.item() * len(y)
                seen += len(y)
            loss_sum /= max(seen, 1)
        self.encoder.eval()
        self.head.eval()
        regrets, unsimulated, hazard = [], 0, 0
        with torch.no_grad():
            for b in range(0, len(held_idx), 256):
                idx = held_idx[b:b + 256]
                x, a, t, _y = self.data.batch(idx, k, temp)
                bias = mask_bias(a)
                pred = self.head(self.encoder(x, bias), t, bias).argmax(-1).numpy()
                for i, p in zip(idx, pred, strict=False):
                    if len(self.data.k[i]) <= 1:
                        continue  # outside hazard: nothing was simulated
                    hazard += 1
                    r = self.data.regret(i, int(p))
                    if r is None:
                        unsimulated += 1
                    else:
                        regrets.append(r)
        # a refused or game-ending choice counts as a regret of 1 (rho units) in the mean
        regrets = np.minimum(np.asarray(regrets), 1.0) if regrets else np.zeros(1)
        return {"samples": n, "configs": k, "loss": round(loss_sum, 4), "held_hazard_states": hazard,
                "held_mean_regret": round(float(np.mean(regrets)), 4), "held_within_0.01": round(float(np.mean(regrets <= 0.01)), 4),
                "held_not_legal": unsimulated, "fit_s": round(time.time() - t0, 1)}

    # ------------------------------------------------------------------ validation
    def validation_episodes(self):
        """The validation scenarios, whole, with the split's seeds; each further repeat draws
        their maintenance again (seed + 1000 r): one lost episode of 8 moves a mean by 10."""
        base = [{"seed": 0, "stress": 1.0} | ep for ep in self.split["valid"]]
        return [ep | {"seed": int(ep["seed"]) + 1000 * r} for r in range(self.args.valid_repeats) for ep in base]

    def validate(self, margin):
        policy = self.policy(margin).eval()
        eps = self.validation_episodes()

        def run(k):
            sim, scores = self.sims[k], []
            for ep in eps[k::len(self.sims)]:
                _, played, max_steps = self.play(sim, ep | {"draw": 0.0}, 0.0, policy, False)
                scores.append(((ep["scenario"], ep["seed"]), gridagent_py.l2rpn_score(self.reference(ep), sim.episode_costs_json()), played / max_steps))
            return scores

        for ep in eps:
            self.reference(ep)  # computed once, outside the threads
        with ThreadPoolExecutor(len(self.sims)) as pool:
            found = {sc: (score, surv) for part in pool.map(run, range(len(self.sims))) for sc, score, surv in part}
        scores = [found[(ep["scenario"], ep["seed"])][0] for ep in eps]
        survival = [found[(ep["scenario"], ep["seed"])][1] for ep in eps]
        return float(np.mean(scores)), float(np.mean(survival)), scores

    def save(self, path, extra):
        torch.save({"encoder": self.encoder.state_dict(), "head": self.head.state_dict(), "table": self.configs.table(),
                    "nodes": self.configs.nodes, "configs": self.configs.state_dict(), "meta": self.meta, "cfg": self.cfg} | extra, path)

    # ------------------------------------------------------------------ main loop
    def run(self):
        t0 = time.time() - self.wall_before
        env_steps = self.env_steps
        for rnd in range(self.start_round, self.args.rounds):
            beta = 1.0 if rnd == 0 else self.args.beta ** rnd
            info = {"round": rnd, "beta": round(beta, 3)} | self.collect(rnd, beta, self.args.windows)
            env_steps += info["env_steps"]
            info |= self.fit(self.args.updates)
            # the margin is chosen with the round, on the validation episodes
            sweep = {m: self.validate(m) for m in self.args.margins}
            margin = max(sweep, key=lambda m: sweep[m][0])
            score, survival, scores = sweep[margin]
            info |= {"margin": margin, "valid_score": round(score, 3), "valid_survival": round(survival, 4),
                     "valid_scores": " ".join(f"{s:.2f}" for s in scores),
                     "valid_by_margin": " ".join(f"{m}:{v[0]:.2f}" for m, v in sweep.items()),
                     "total_env_steps": env_steps, "wall_s": round(time.time() - t0, 1)}
            print(json.dumps(info), flush=True)
            new = not self.log_path.exists()
            with open(self.log_path, "a", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(info))
                if new:
                    w.writeheader()
                w.writerow(info)
            state = {"round": rnd, "margin": margin, "valid_score": score, "valid_survival": survival, "env_steps": env_steps, "samples": len(self.data)}
            if score > self.best:
                self.best = score
                self.save(self.out / "best.pt", state)
            # what --resume needs to go on after this round (the latest round, best or not); each
            # file replaces the previous one only once it is whole
            self.data.save(self.out / "samples.tmp.npz")
            os.replace(self.out / "samples.tmp.npz", self.out / "samples.npz")
            self.save(self.out / "last.tmp.pt", state | {"best": self.best, "wall_s": round(time.time() - t0, 1),
                                                         "rng": self.rng.bit_generator.state, "torch_rng": torch.get_rng_state()})
            os.replace(self.out / "last.tmp.pt", self.out / "last.pt")
        if not self.log_path.exists():
            raise SystemExit(f"{self.log_path}: no round played (--rounds {self.args.rounds}, resumed at round {self.start_round})")
        plot_rounds(self.log_path, self.out / "clone_curve.png")
        return self.out / "best.pt"


def plot_rounds(log_csv, out_png, references=None):
    """Validation score per round (the chosen margin, and every margin tried), and the fit
    diagnostics; `references` draws horizontal lines (e.g. {"greedy": 61.4})."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    with open(log_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    rounds = [int(r["round"]) for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    a.plot(rounds, [float(r["valid_score"]) for r in rows], marker="o", label="chosen margin", color="black")
    margins = [kv.split(":")[0] for kv in rows[0]["valid_by_margin"].split()]
    for m in margins:
        ys = [float(dict(kv.split(":") for kv in r["valid_by_margin"].split())[m]) for r in rows]
        a.plot(rounds, ys, marker=".", alpha=0.5, label=f"margin {m}")
    for name, y in (references or {}).items():
        a.axhline(y, linestyle="--", linewidth=1, color="grey")
        a.text(rounds[0], y + 1, name, fontsize=8, color="grey")
    a.set_xticks(rounds)
    a.set_xlabel("DAgger round")
    a.set_ylabel("validation L2RPN 2020 score")
    a.set_title("validation (whole validation scenarios)")
    a.legend(fontsize=7)
    a.grid(alpha=0.3)
    b.plot(rounds, [float(r["held_within_0.01"]) for r in rows], marker="o", label="held-out states: choice within 0.01 of the best max rho")
    b.plot(rounds, [float(r["train_survival"]) for r in rows], marker="o", label="training windows survived (played goals)")
    b.set_xticks(rounds)
    b.set_ylim(0, 1.05)
    b.set_xlabel("DAgger round")
    b.set_title("fit and rollouts")
    b.legend(fontsize=7)
    b.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out_png, dpi=90)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m train.clone", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", required=True)
    ap.add_argument("--out", help="run folder; default runs/<env>_clone")
    ap.add_argument("--export", help="model folder for the best round's policy; default: not exported")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--windows", type=int, default=400, help="training windows played per round")
    ap.add_argument("--updates", type=int, default=600, help="gradient steps per round (batches of `batch` states drawn from all rounds' states)")
    ap.add_argument("--beta", type=float, default=0.5, help="round r plays the expert's goal with probability beta**r (round 0: 1)")
    ap.add_argument("--margins", type=float, nargs="+", default=[0.0, 1.0, 2.0, 3.0, 5.0],
                    help="logit margins by which a change must beat keeping the topology, tried on validation each round")
    ap.add_argument("--workers", type=int, default=2, help="episodes played at once (threads; the simulator releases the GIL)")
    ap.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--resume", help="checkpoint to go on from (<out>/last.pt, or a best.pt): its network, normalisation, table and round; "
                                     "its samples.npz when beside it. --rounds counts all rounds, those already played included")
    ap.add_argument("--config", help="JSON overriding the network settings, e.g. '{\"width\": 64}'")
    ap.add_argument("--maintenance-horizon", type=int, default=0,
                    help="steps ahead the features see a scheduled maintenance (a sixth feature per frame; 0: the paper's five)")
    ap.add_argument("--lookahead", type=int, default=0,
                    help="the expert also simulates the lines whose maintenance starts within this many steps out, and scores each split by the worse max rho")
    ap.add_argument("--safe-rho", type=float, default=None,
                    help="the expert keeps the topology while doing nothing's simulated max rho stays below this (absent: it plays any split that lowers the max rho)")
    ap.add_argument("--hazard-share", type=float, default=None,
                    help="share of each batch drawn from the states where the expert searched (absent: uniform over all labelled states)")
    ap.add_argument("--valid-repeats", type=int, default=1,
                    help="validation plays the validation scenarios this many times (maintenance seeds: the split's, then + 1000 r)")
    args = ap.parse_args(argv)
    args.out = args.out or (str(pathlib.Path(args.resume).parent) if args.resume else f"runs/{env_name(args.env)}_clone")
    cloner = Cloner(args)
    best = cloner.run()
    if args.export:
        from .export import export_policy
        policy, ck = load_policy(best)
        out = export_policy(policy, ck["meta"], cloner.env_dir, args.export,
                            {"trainer": "train/clone.py (DAgger of the search expert, python -m train.clone)", "updates": 0,
                             "env_steps": int(ck["env_steps"]), "seed": args.seed,
                             "notes": json.dumps({"cfg": ck["cfg"], "round": ck["round"], "margin": ck.get("margin"), "samples": ck["samples"], "configs": len(ck["table"]),
                                                  "valid_score": ck["valid_score"], "valid_survival": ck["valid_survival"]})})
        print(f"exported {best} -> {out}")


if __name__ == "__main__":
    main()
