"""Episode splits (train/splits.json), feature normalisation statistics, and the glue to
the Rust simulator (gridagent_py)."""
import json
import os
import pathlib

import gridagent_py
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
SPLITS_FILE = pathlib.Path(__file__).with_name("splits.json")


def env_name(env_dir):
    return pathlib.Path(env_dir).resolve().name


def split_of(env_dir):
    """The env's entry of train/splits.json as the Rust side reads it (agent::splits, the same
    reader as grid-eval's --split; defaults filled in)."""
    try:
        return json.loads(gridagent_py.split(str(SPLITS_FILE), env_name(env_dir)))
    except ValueError as e:
        raise SystemExit(str(e)) from None


def to_state(raw, n, f):
    x, a, t = raw
    return (np.frombuffer(x, np.float32).reshape(n, f), np.frombuffer(a, np.float32).reshape(n, n), np.frombuffer(t, np.float32).reshape(n))


def power_statistics(env_dir, split, rng, episodes=6, params=None):
    """Mean / std of every node's active power over do-nothing runs of training windows."""
    env = gridagent_py.Env(str(env_dir), params)
    samples = []
    tr = split["train"]
    for _ in range(episodes):
        sc = tr["scenarios"][rng.integers(len(tr["scenarios"]))]
        start = int(tr["starts"][rng.integers(len(tr["starts"]))])
        stress = float(tr["stress"][rng.integers(len(tr["stress"]))])
        env.reset(sc, seed=int(rng.integers(1 << 30)), start=start, max_steps=tr["max_steps"], stress=stress)
        samples.append(env.node_power())
        while True:
            _, _, done, _ = env.step("{}")
            if done:
                break
            samples.append(env.node_power())
    arr = np.asarray(samples, np.float64)
    mean = arr.mean(axis=0)
    # as measured: the features (agent::features, in Rust) treat a std below 1e-5 as 1
    std = arr.std(axis=0)
    return mean.astype(np.float32).tolist(), std.astype(np.float32).tolist(), len(samples)


def cache_dir():
    """Where do-nothing reference runs of the score are cached: $GRIDAGENT_CACHE, as for
    `grid-eval`, else target/score-cache."""
    return os.environ.get("GRIDAGENT_CACHE") or str(ROOT / "target" / "score-cache")


def score_reference(env_dir, ep, params=None):
    """The L2RPN 2020 score's reference runs (do-nothing and its losses) of episode `ep` (JSON)."""
    ep = {"seed": 0, "stress": 1.0} | ep
    return gridagent_py.score_reference(str(env_dir), ep["scenario"], seed=ep["seed"], start=ep["start"], max_steps=ep["max_steps"],
                                        stress=ep["stress"], cache_dir=cache_dir(), params=params)


class References:
    """The score's reference runs per episode, computed once per episode (memoised)."""

    def __init__(self, env_dir, params=None):
        self.env_dir, self.params, self.cache = env_dir, params, {}

    def __call__(self, ep):
        key = json.dumps(ep, sort_keys=True)
        if key not in self.cache:
            self.cache[key] = score_reference(self.env_dir, ep, self.params)
        return self.cache[key]


def fitted_meta(env_dir, split, rng, params=None, reconnection="any", recovery_rho=None, maintenance_horizon=0):
    """A fresh `model.json` for the env: SMAAC defaults, the feature normalisation fitted on
    do-nothing runs of training windows, the agent's reconnection (and recovery) rule, and
    how far ahead the features see scheduled maintenance (0: not at all, the paper's input).
    Returns (meta, number of observations fitted on)."""
    mean, std, n = power_statistics(env_dir, split, rng, params=params)
    meta = json.loads(gridagent_py.default_meta(str(env_dir), mean, std, int(split["mask"]), int(maintenance_horizon),
                                                reconnection=reconnection, recovery_rho=recovery_rho))
    return meta, n
