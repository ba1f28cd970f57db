#!/usr/bin/env python3
"""Play one episode of a Grid2Op env (real Grid2Op + LightSimBackend) with a grid-agent
server deciding, and check every action it sent was legal in Grid2Op.

    python clients/python/play_episode.py --env data/rte_case5_example --chronic 0 --max-steps 300 \
        --url http://127.0.0.1:8080 [--forecast]

Prints one JSON line: {"steps_played", "max_steps", "illegal", "ambiguous", "actions", "done_by"},
with `--trace` also "trace": [[step, topo_vect, line_status], ...] after every step whose action
did something (what the action left in Grid2Op, comparable with any simulator's). `--chronic` is an index or a scenario name.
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
from gridagent_client import GridAgentClient  # noqa: E402
from lightsim2grid import LightSimBackend  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", required=True)
    ap.add_argument("--chronic", default="0")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-steps", type=int, default=300)
    ap.add_argument("--url", default="http://127.0.0.1:8080")
    ap.add_argument("--model")
    ap.add_argument("--trace", action="store_true")
    ap.add_argument("--forecast", action="store_true", help="send the horizon-1 forecast with every observation")
    ap.add_argument("--stop-after", type=int, help="play the episode at its full length (no --max-steps) but stop after "
                    "this many steps: Grid2Op draws the random maintenance for the episode's length, so a shortened "
                    "episode gets another schedule than the full one")
    args = ap.parse_args()
    env = grid2op.make(args.env, backend=LightSimBackend())
    agent = GridAgentClient(env.action_space, args.url, args.model, forecast=args.forecast)
    names = [str(p).rstrip("/").split("/")[-1] for p in env.chronics_handler.subpaths]
    env.set_id(names.index(args.chronic) if args.chronic in names else int(args.chronic))
    obs = env.reset(seed=args.seed, options=None if args.stop_after else {"max step": args.max_steps})
    agent.reset(obs)
    steps = illegal = ambiguous = actions = 0
    reward, done, info = 0.0, False, {}
    trace = []
    while not done and steps != args.stop_after:
        act = agent.act(obs, reward, done)
        acted = act != env.action_space({})
        actions += int(acted)
        obs, reward, done, info = env.step(act)
        steps += 1
        if acted and not info.get("exception"):
            trace.append([steps, [int(b) for b in obs.topo_vect], [bool(s) for s in obs.line_status]])
        illegal += int(info["is_illegal"])
        ambiguous += int(info["is_ambiguous"])
    agent.close()
    out = {"steps_played": steps, "max_steps": int(env.max_episode_duration()), "illegal": illegal, "ambiguous": ambiguous,
           "actions": actions, "done_by": str(info["exception"][0])[:160] if info.get("exception") else "end of data" if done else "--stop-after"}
    if args.trace:
        out["trace"] = trace
    print(json.dumps(out))
    return 1 if illegal or ambiguous else 0


if __name__ == "__main__":
    sys.exit(main())
