#!/usr/bin/env python3
"""Side-by-side time per `step` of a do-nothing episode: Grid2Op 1.12 + LightSimBackend, and
our env (grid crate, release build), on the same scenario, in the same run: 5, 14, 36 and
118 buses, one episode of each in turn.

    .venv/bin/python tools/bench/env_vs_grid2op.py
"""
import json
import pathlib
import subprocess
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "reference"))
import numpy as np  # noqa: E402
from _common import FIXTURES, ROOT, env_path, make_env  # noqa: E402

CASES = [  # env, scenario, maintenance schedule Grid2Op drew for seed 0 (if random)
    ("rte_case5_example", "13", None),
    ("l2rpn_case14_sandbox", "0000", None),
    ("l2rpn_wcci_2020", "Scenario_april_000", "maintenance_l2rpn_wcci_2020_Scenario_april_000_seed0.csv.bz2"),
    ("rte_case118_example", "0000", None),  # from the grid2op wheel: how the cost grows to 118 buses
]
ROUNDS = 7


def grid2op_episode(env, idx):
    """One do-nothing episode of Grid2Op; returns (steps, median µs, mean µs) of its steps."""
    env.set_id(idx)
    env.reset(seed=0)
    dn = env.action_space({})
    times = []
    while True:
        t = time.perf_counter()
        _, _, done, _ = env.step(dn)
        times.append((time.perf_counter() - t) * 1e6)
        if done:
            return len(times), float(np.median(times)), float(np.mean(times))


def main():
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "grid", "--example", "episode_timing"], cwd=ROOT, check=True)
    exe = ROOT / "target" / "release" / "examples" / "episode_timing"
    print(f"{'env':<24} {'scenario':<20} {'steps':>6} {'Grid2Op median':>15} {'ours median':>12} {'speed-up':>9} {'(mean)':>8}"
          f"   {'rounds':>10}")
    for name, scen, maint in CASES:
        env = make_env(name)
        idx = [str(p).rstrip("/").split("/")[-1] for p in env.chronics_handler.subpaths].index(scen)
        args = [str(exe), str(env_path(name)), scen, str(FIXTURES / maint) if maint else "-", "2"]
        g_rounds, o_rounds = [], []
        # one episode of Grid2Op's, then two of ours, in turn: both meet the same periods of this
        # shared machine, whose speed moves by up to 2x from one second to the next
        for _ in range(ROUNDS):
            g_rounds.append(grid2op_episode(env, idx))
            ours = json.loads(subprocess.run(args, capture_output=True, text=True, check=True).stdout)
            assert ours["steps_played"] == g_rounds[-1][0], (name, ours["steps_played"], g_rounds[-1][0])
            o_rounds.append((ours["median_step_us"], ours["mean_step_us"]))
        ratios = [g[1] / o[0] for g, o in zip(g_rounds, o_rounds, strict=True)]
        g_med, g_mean = np.median([r[1] for r in g_rounds]), np.mean([r[2] for r in g_rounds])
        o_med, o_mean = np.median([r[0] for r in o_rounds]), np.mean([r[1] for r in o_rounds])
        print(f"{name:<24} {scen:<20} {g_rounds[0][0]:>6} {g_med:>12.1f} µs {o_med:>9.1f} µs "
              f"{g_med / o_med:>8.1f}x {g_mean / o_mean:>7.1f}x   {min(ratios):.1f}-{max(ratios):.1f}x")
    print(f"speed-up = Grid2Op step time / ours, medians over {ROUNDS} rounds of each side's median step (mean: "
          "of the mean steps); rounds = the lowest and highest ratio of one round's medians")


if __name__ == "__main__":
    main()
