#!/usr/bin/env python3
"""What one SAC update of the trainer (train/sac.py: critics + encoder, the actor every
`actor_delay` updates, alpha, target soft updates) costs on this machine for the WCCI grid, by
network width and blocks (encoder + actor + critic graph-attention blocks).

    .venv/bin/python tools/bench/update_cost.py [--threads 1] [--batch 64] [--updates 20]

The replay holds real WCCI states (do-nothing observations of the generated set, the agent's
own feature extraction through the bindings), so the graph has its real sparsity (177 nodes,
a handful of neighbours each); attention runs on its edge list (train/model.py). Prints one
line per size: parameters, median and p90 ms per update, and updates per hour.
"""
import argparse
import json
import pathlib
import sys
import time

import numpy as np
import torch

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import gridagent_py  # noqa: E402

from train.data import to_state  # noqa: E402
from train.loop import COMMON, DEFAULTS  # noqa: E402
from train.sac import SMAAC, Replay  # noqa: E402

SIZES = [  # width, heads, encoder, actor, critic blocks
    (32, 4, 2, 1, 1),
    (64, 4, 2, 1, 1),
    (64, 8, 3, 2, 1),
    (128, 8, 3, 2, 1),
    (128, 8, 6, 3, 1),  # the official WCCI network
]


def real_states(env_dir, n):
    """`n` SMAAC states of do-nothing runs (the served feature extraction)."""
    sim = gridagent_py.SmaacSim(env_dir, gridagent_py.default_meta(env_dir, [0.0] * 177, [1.0] * 177, 5), None)
    nodes, feats, _ = sim.shapes
    names = sim_scenarios(env_dir)
    out = []
    k = 0
    while len(out) < n:
        out.append(to_state(sim.reset(names[k % len(names)], k, 0, 300, 1.0, None), nodes, feats))
        k += 1
    return out


def sim_scenarios(env_dir):
    return gridagent_py.Env(env_dir, None).scenarios()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", default=str(ROOT / "data/l2rpn_wcci_2020_generated"))
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--updates", type=int, default=20)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    states = real_states(args.env, 32)
    n, f = states[0][0].shape
    g = 79
    cfg0 = COMMON | DEFAULTS["l2rpn_wcci_2020_generated"]
    for width, heads, enc, act, crit in SIZES:
        cfg = cfg0 | {"width": width, "heads": heads, "enc_blocks": enc, "actor_blocks": act, "critic_blocks": crit, "batch": args.batch, "actor_delay": 2}
        agent = SMAAC(n, f, g, cfg, torch.device("cpu"))
        replay = Replay(512, n, f, g, 0)
        rng = np.random.default_rng(0)
        for i in range(512):
            s, s2 = states[i % len(states)], states[(i + 1) % len(states)]
            replay.add(s, rng.uniform(-1, 1, g).astype(np.float32), float(rng.normal()), s2, False)
        params = sum(p.numel() for p in list(agent.encoder.parameters()) + list(agent.actor.parameters()) + list(agent.q.parameters()))
        agent.update(replay)  # warm-up
        times = []
        for _ in range(args.updates):
            t = time.perf_counter()
            agent.update(replay)
            times.append(time.perf_counter() - t)
        ms = np.array(times) * 1e3
        p50, p90 = np.percentile(ms, 50), np.percentile(ms, 90)
        print(json.dumps({"width": width, "heads": heads, "blocks": [enc, act, crit], "params": params, "batch": args.batch,
                          "threads": args.threads, "ms_p50": round(float(p50), 1), "ms_p90": round(float(p90), 1),
                          "updates_per_hour": int(3600e3 / p50)}), flush=True)


if __name__ == "__main__":
    main()
