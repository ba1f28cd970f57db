#!/usr/bin/env python3
"""Side-by-side time per `step` of a do-nothing episode: Grid2Op 1.12 + LightSimBackend, and
our env (grid crate, release build), on the same scenario, in the same run: 5, 14, 36 and
118 buses.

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


def grid2op_episode(name, scenario, repeats=3):
    env = make_env(name)
    idx = [str(p).rstrip("/").split("/")[-1] for p in env.chronics_handler.subpaths].index(scenario)
    times = []
    steps = 0
    for _ in range(repeats):
        env.set_id(idx)
        env.reset(seed=0)
        dn = env.action_space({})
        steps = 0
        while True:
            t = time.perf_counter()
            _, _, done, _ = env.step(dn)
            times.append((time.perf_counter() - t) * 1e6)
            steps += 1
            if done:
                break
    return steps, float(np.median(times)), float(np.mean(times))


def main():
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "grid", "--example", "episode_timing"], cwd=ROOT, check=True)
    exe = ROOT / "target" / "release" / "examples" / "episode_timing"
    print(f"{'env':<24} {'scenario':<20} {'steps':>6} {'Grid2Op median':>15} {'ours median':>12} {'speed-up':>9} {'(mean)':>8}")
    for name, scen, maint in CASES:
        g_steps, g_med, g_mean = grid2op_episode(name, scen)
        args = [str(exe), str(env_path(name)), scen, str(FIXTURES / maint) if maint else "-", "3"]
        ours = json.loads(subprocess.run(args, capture_output=True, text=True, check=True).stdout)
        assert ours["steps_played"] == g_steps, (name, ours["steps_played"], g_steps)
        print(f"{name:<24} {scen:<20} {g_steps:>6} {g_med:>12.1f} µs {ours['median_step_us']:>9.1f} µs "
              f"{g_med / ours['median_step_us']:>8.1f}x {g_mean / ours['mean_step_us']:>7.1f}x")
    print("speed-up = Grid2Op step time / ours (median over every step of 3 episodes each)")


if __name__ == "__main__":
    main()
