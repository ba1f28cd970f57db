#!/usr/bin/env python3
"""Play one episode of a Grid2Op env (real Grid2Op + LightSimBackend) with a grid-agent
server deciding, and check every action it sent was legal in Grid2Op.

    python clients/python/play_episode.py --env data/rte_case5_example --chronic 0 --max-steps 300 \
        --url http://127.0.0.1:8080

Prints one JSON line: {"steps_played", "max_steps", "illegal", "ambiguous", "actions", "done_by"}.
Exit code 1 if any action was illegal or ambiguous.
"""
import argparse
import json
import pathlib
import sys
import warnings

warnings.filterwarnings("ignore")
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

import grid2op  # noqa: E402
from lightsim2grid import LightSimBackend  # noqa: E402

from gridagent_client import GridAgentClient  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", required=True)
    ap.add_argument("--chronic", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-steps", type=int, default=300)
    ap.add_argument("--url", default="http://127.0.0.1:8080")
    ap.add_argument("--model")
    args = ap.parse_args()
    env = grid2op.make(args.env, backend=LightSimBackend())
    agent = GridAgentClient(env.action_space, args.url, args.model)
    env.set_id(args.chronic)
    obs = env.reset(seed=args.seed, options={"max step": args.max_steps})
    agent.reset(obs)
    steps = illegal = ambiguous = actions = 0
    reward, done, info = 0.0, False, {}
    while not done:
        act = agent.act(obs, reward, done)
        actions += int(act != env.action_space({}))
        obs, reward, done, info = env.step(act)
        steps += 1
        illegal += int(info["is_illegal"])
        ambiguous += int(info["is_ambiguous"])
    agent.close()
    out = {"steps_played": steps, "max_steps": int(env.max_episode_duration()), "illegal": illegal, "ambiguous": ambiguous,
           "actions": actions, "done_by": str(info["exception"][0])[:160] if info.get("exception") else "end of data"}
    print(json.dumps(out))
    return 1 if illegal or ambiguous else 0


if __name__ == "__main__":
    sys.exit(main())
