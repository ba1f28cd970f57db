"""Episode splits (train/splits.json), feature normalisation statistics, and the glue to
the Rust simulator (gridagent_py)."""
import json
import pathlib

import numpy as np

import gridagent_py

ROOT = pathlib.Path(__file__).resolve().parents[1]
SPLITS = json.loads((pathlib.Path(__file__).with_name("splits.json")).read_text())


def env_name(env_dir):
    return pathlib.Path(env_dir).resolve().name


def split_of(env_dir):
    name = env_name(env_dir)
    if name not in SPLITS:
        raise SystemExit(f"no split for {name} in train/splits.json (known: {[k for k in SPLITS if not k.startswith('_')]})")
    return SPLITS[name]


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
    std = arr.std(axis=0)
    std[std < 1e-5] = 1.0
    return mean.astype(np.float32).tolist(), std.astype(np.float32).tolist(), len(samples)
