"""Environment steps per second: gridagent_py.gym.GridEnv against Grid2Op's gym_compat.GymEnv on
LightSim2Grid, the same spaces (Box over rho, line_status, topo_vect; the same discrete action list)
and the same random actions (do-nothing, 2 % a line's disconnection or reconnection), in one run.

    .venv/bin/python tools/bench/gym_vs_grid2op.py [--steps 2000] [--envs rte_case5_example ...]

Each env plays `--steps` steps (reset on a game over or the scenario's end, reset time included);
prints one line per env and the ratio, then the same with `--vector` copies of each in
`gymnasium.vector.SyncVectorEnv` (one process) and `AsyncVectorEnv` (one subprocess each), steps
summed over the copies.
"""

import argparse
import functools
import time
import warnings

import numpy as np

warnings.filterwarnings("ignore")

from gridagent_py.gym import GridEnv, default_actions  # noqa: E402

ATTRS = ["rho", "line_status", "topo_vect"]


def ours(env_dir):
    return GridEnv(env_dir, obs_attr_to_keep=ATTRS)


def theirs(env_dir, actions):
    import grid2op
    from grid2op.gym_compat import BoxGymObsSpace, DiscreteActSpace, GymEnv
    from lightsim2grid import LightSimBackend

    g = grid2op.make(env_dir, backend=LightSimBackend())
    env = GymEnv(g)
    env.observation_space = BoxGymObsSpace(g.observation_space, attr_to_keep=ATTRS)
    env.action_space = DiscreteActSpace(g.action_space, action_list=[g.action_space(a) for a in actions])
    return env


def random_action(rng, n):
    """Do-nothing (index 0), 2 % of the time another entry of the list."""
    return int(rng.integers(1, n)) if rng.random() < 0.02 else 0


def steps_per_second(env, steps, seed):
    rng = np.random.default_rng(seed)
    n = env.action_space.n
    env.reset(seed=seed, options={"time serie id": 0})
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(random_action(rng, n))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - t0)


def vector_steps_per_second(kind, make, copies, steps, seed):
    import gymnasium

    envs = getattr(gymnasium.vector, kind)([make] * copies)
    try:
        rng = np.random.default_rng(seed)
        n = envs.single_action_space.n
        envs.reset(seed=[seed + k for k in range(copies)], options={"time serie id": 0})
        t0 = time.perf_counter()
        for _ in range(steps):
            # a finished copy resets on its next step (gymnasium's autoreset)
            envs.step(np.array([random_action(rng, n) for _ in range(copies)]))
        return copies * steps / (time.perf_counter() - t0)
    finally:
        envs.close()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--envs", nargs="+", default=["rte_case5_example", "l2rpn_case14_sandbox", "l2rpn_wcci_2020"])
    ap.add_argument("--vector", type=int, default=2, help="copies in the vector env rows (0: none)")
    args = ap.parse_args()
    print(f"{'env':<24} {'form':>16} {'gridagent steps/s':>18} {'Grid2Op GymEnv steps/s':>23} {'ratio':>7}")
    for name in args.envs:
        env_dir = f"data/{name}"
        mine = ours(env_dir)
        actions = default_actions(len(mine.layout["line_or_pos_topo_vect"]))
        a = steps_per_second(mine, args.steps, 0)
        b = steps_per_second(theirs(env_dir, actions), args.steps, 0)
        print(f"{name:<24} {'one env':>16} {a:>18.0f} {b:>23.0f} {a / b:>7.1f}", flush=True)
        for kind in ("SyncVectorEnv", "AsyncVectorEnv") if args.vector > 0 else ():
            a = vector_steps_per_second(kind, functools.partial(ours, env_dir), args.vector, args.steps, 0)
            b = vector_steps_per_second(kind, functools.partial(theirs, env_dir, actions), args.vector, args.steps, 0)
            form = f"{kind[:-9].lower()} x{args.vector}"
            print(f"{name:<24} {form:>16} {a:>18.0f} {b:>23.0f} {a / b:>7.1f}", flush=True)


if __name__ == "__main__":
    main()
