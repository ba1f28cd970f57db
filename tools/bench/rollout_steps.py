#!/usr/bin/env python3
"""Environment steps per second of the trainer's rollout loop (`gridagent_py.SmaacSim.advance`,
the simulator and SMAAC's features and rules in Rust, as `train/loop.py` plays its episodes), per
core: one simulator on one thread, then one per core in threads (the simulator releases the GIL).

The goal is always the current topology (with the reconnection and recovery rules of the model),
so what is timed is the simulator, not a policy.

    .venv/bin/python tools/bench/rollout_steps.py [--env data/l2rpn_wcci_2020] [--seconds 10]
"""
import argparse
import json
import os
import pathlib
import time
from concurrent.futures import ThreadPoolExecutor

import gridagent_py

ROOT = pathlib.Path(__file__).resolve().parents[2]


def play(sim, scenarios, seconds):
    """Episodes one after the other until `seconds` have passed; returns (steps, wall s)."""
    steps, t0, k = 0, time.perf_counter(), 0
    while time.perf_counter() - t0 < seconds:
        sim.reset(scenarios[k % len(scenarios)], seed=k)
        k += 1
        done = False
        while not done and time.perf_counter() - t0 < seconds:
            _, _, done, _, n, _ = sim.advance(sim.current_goal())
            steps += n
    return steps, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", default=str(ROOT / "data" / "l2rpn_wcci_2020"))
    ap.add_argument("--model", default=None, help="model folder (default models/<env name>)")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    args = ap.parse_args()
    name = pathlib.Path(args.env).name
    meta = (pathlib.Path(args.model) if args.model else ROOT / "models" / name) / "model.json"
    meta_json = meta.read_text()
    scenarios = gridagent_py.Env(args.env).scenarios()
    rows = []
    for threads in sorted({1, args.threads}):
        sims = [gridagent_py.SmaacSim(args.env, meta_json) for _ in range(threads)]
        with ThreadPoolExecutor(threads) as pool:
            results = list(pool.map(lambda s: play(s, scenarios, args.seconds), sims))
        total = sum(s for s, _ in results)
        wall = max(w for _, w in results)
        rows.append((threads, total / wall, total / wall / threads))
    print(json.dumps({"env": name, "rows": [{"threads": t, "steps_per_s": round(r), "per_core": round(c)} for t, r, c in rows]}))
    for t, r, c in rows:
        print(f"{name}: {t} thread(s): {r:,.0f} steps/s, {c:,.0f} per core")


if __name__ == "__main__":
    main()
