"""PPO from RLlib on `gridagent_py.gym.GridEnv`, on a Ray cluster (a local one by default), as
l2rpn-baselines' PPO_RLLIB trains on Grid2Op's `gym_compat`: a few iterations, a checkpoint, and the
restored policy's actions on one episode.

    python -m train.rllib_ppo --env data/rte_case5_example --iterations 3 --out target/rllib/report.json

The report (`--out`, JSON) gives each iteration's sampled steps and mean episode return, the checkpoint
folder, and the restored module's greedy actions: a file rather than stdout, where Ray's workers also print.
"""

import argparse
import json
import math
import os
from pathlib import Path

ENV_NAME = "gridagent"


def make_env(config):
    # imported here: an env runner is its own process, and registers the env on first use
    from gridagent_py.gym import GridEnv

    return GridEnv(**dict(config))


def build_config(env_dir, env_runners, batch, seed):
    from ray.rllib.algorithms.ppo import PPOConfig

    return (
        PPOConfig()
        .environment(ENV_NAME, env_config={"env_dir": str(env_dir)})
        .framework("torch")
        .env_runners(num_env_runners=env_runners, num_envs_per_env_runner=1, sample_timeout_s=600)
        .learners(num_learners=0)
        .training(train_batch_size_per_learner=batch, minibatch_size=max(16, batch // 4), num_epochs=2, lr=3e-4)
        .debugging(seed=seed)
    )


def greedy_actions(algo_path, env_dir, steps, seed):
    """Restores the checkpoint and plays its module's most likely action for `steps` steps."""
    import numpy as np
    import torch
    from ray.rllib.algorithms.algorithm import Algorithm

    algo = Algorithm.from_checkpoint(algo_path)
    try:
        module = algo.get_module()
        env = make_env({"env_dir": env_dir})
        obs, _ = env.reset(seed=seed)
        actions, rewards = [], []
        for _ in range(steps):
            out = module.forward_inference({"obs": torch.as_tensor(np.asarray(obs)[None])})
            action = int(torch.argmax(out["action_dist_inputs"][0]))
            if not env.action_space.contains(action):
                raise RuntimeError(f"the restored policy chose {action}, outside {env.action_space}")
            obs, reward, terminated, truncated, _ = env.step(action)
            actions.append(action)
            rewards.append(float(reward))
            if terminated or truncated:
                break
        return actions, rewards
    finally:
        algo.stop()


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m train.rllib_ppo", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", required=True, help="Grid2Op env folder (data/<name>)")
    ap.add_argument("--iterations", type=int, default=3, help="PPO training iterations (default 3)")
    ap.add_argument("--batch", type=int, default=256, help="environment steps per iteration (default 256)")
    ap.add_argument("--env-runners", type=int, default=1, help="Ray actors that sample the env (default 1; 0: the driver samples)")
    ap.add_argument("--address", default="local", help="Ray cluster address, or `local` (default): a local instance")
    ap.add_argument("--num-cpus", type=int, default=2, help="with --address local: CPUs of the local instance (default 2)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--play-steps", type=int, default=50, help="steps the restored policy plays after training (default 50)")
    ap.add_argument("--out", required=True, help="report (JSON); the checkpoint goes to a `checkpoint` folder beside it")
    args = ap.parse_args(argv)
    if args.iterations < 1 or args.batch < 16:
        ap.error("--iterations must be >= 1 and --batch >= 16")
    env_dir = str(Path(args.env).resolve())
    if not Path(env_dir).is_dir():
        ap.error(f"--env {args.env}: no such folder")
    out = Path(args.out).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)

    import ray
    from ray.tune.registry import register_env

    if args.address == "local":
        ray.init(num_cpus=args.num_cpus, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=args.address, log_to_driver=False)
    try:
        register_env(ENV_NAME, make_env)
        config = build_config(env_dir, args.env_runners, args.batch, args.seed)
        algo = config.build_algo()
        iterations = []
        for i in range(args.iterations):
            result = algo.train()
            runners = result.get("env_runners", {})
            ret = runners.get("episode_return_mean")
            iterations.append({
                "iteration": i + 1,
                "env_steps_sampled": int(runners.get("num_env_steps_sampled_lifetime", 0)),
                "episode_return_mean": None if ret is None or math.isnan(ret) else float(ret),
                "episodes": int(runners.get("num_episodes_lifetime", 0)),
            })
        checkpoint = out.parent / "checkpoint"
        algo.save_to_path(str(checkpoint))
        algo.stop()
        actions, rewards = greedy_actions(str(checkpoint), env_dir, args.play_steps, args.seed)
    finally:
        ray.shutdown()
    report = {"env": env_dir, "env_runners": args.env_runners, "iterations": iterations, "checkpoint": str(checkpoint),
              "restored_actions": actions, "restored_rewards": rewards}
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(report, indent=1))
    os.replace(tmp, out)


if __name__ == "__main__":
    main()
