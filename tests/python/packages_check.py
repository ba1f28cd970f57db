"""The installed packages, as a user gets them in a clean venv (scripts/test.sh builds one):
gridagent-client (`pip install ./clients/python`) plays an episode in Grid2Op's own Runner against
a running grid-agent server, and gridagent-py (the wheel `maturin build` makes) plays do-nothing
steps of the same env, and its gymnasium env (`gymnasium.make("gridagent/GridEnv-v0")`) too. Prints one JSON line; run by tests/tests/python_packages.rs.

    python tests/python/packages_check.py --url http://127.0.0.1:PORT --env data/rte_case5_example
"""
import argparse
import json
import warnings

warnings.filterwarnings("ignore")

import grid2op  # noqa: E402
import gridagent_client  # noqa: E402
import gridagent_py  # noqa: E402
import gymnasium  # noqa: E402
from grid2op.Runner import Runner  # noqa: E402
from gridagent_client import GridAgentClient  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--url", required=True)
    ap.add_argument("--env", required=True)
    ap.add_argument("--max-steps", type=int, default=100)
    args = ap.parse_args()

    env = grid2op.make(args.env)
    agent = GridAgentClient(env.action_space, url=args.url)
    runner = Runner(**env.get_params_for_runner(), agentClass=None, agentInstance=agent)
    (_path, chronic, _reward, steps, max_steps), = runner.run(nb_episode=1, max_iter=args.max_steps, env_seeds=[0], agent_seeds=[0])
    agent.close()

    sim = gridagent_py.Env(args.env)
    sim.reset(sim.scenarios()[0])
    sim_steps = 0
    done = False
    while not done and sim_steps < args.max_steps:
        _r, _cost, done, _info = sim.step("{}")
        sim_steps += 1

    # the wheel's gymnasium env, registered on import (installed with its [gym] extra)
    gym_env = gymnasium.make("gridagent/GridEnv-v0", env_dir=args.env)
    gym_env.reset(seed=0, options={"time serie id": 0})
    gym_steps = 0
    for _ in range(args.max_steps):
        _obs, _r, terminated, truncated, _info = gym_env.step(0)
        gym_steps += 1
        if terminated or truncated:
            break

    print(json.dumps({
        "client_module": gridagent_client.__file__,
        "bindings_module": gridagent_py.__file__,
        "runner_chronic": str(chronic),
        "runner_steps": int(steps),
        "runner_max_steps": int(max_steps),
        "bindings_steps": sim_steps,
        "gym_module": gymnasium.__file__,
        "gym_steps": gym_steps,
    }))


if __name__ == "__main__":
    main()
