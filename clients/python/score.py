#!/usr/bin/env python3
"""Grid2Op's own ScoreL2RPN2020 for a grid-agent server, computed by real Grid2Op (its
Runner plays the episodes, this client asks the server for every action).

    python clients/python/score.py --env data/l2rpn_wcci_2020 --episodes 1 --url http://127.0.0.1:8080

The env folder is copied to a temporary directory first: ScoreL2RPN2020 writes its
reference statistics next to the data.
"""
import argparse
import os
import pathlib
import shutil
import sys
import tempfile
import warnings

warnings.filterwarnings("ignore")
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

import grid2op  # noqa: E402
from grid2op.utils import ScoreL2RPN2020  # noqa: E402
from lightsim2grid import LightSimBackend  # noqa: E402

from gridagent_client import GridAgentClient  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", required=True)
    ap.add_argument("--episodes", type=int, default=1)
    ap.add_argument("--max-steps", type=int, default=-1)
    ap.add_argument("--url", default="http://127.0.0.1:8080")
    ap.add_argument("--model")
    ap.add_argument("--forecast", action="store_true", help="send the horizon-1 forecast with every observation")
    args = ap.parse_args()
    tmp = tempfile.mkdtemp()
    try:
        dst = os.path.join(tmp, pathlib.Path(args.env).name)
        shutil.copytree(args.env, dst)
        env = grid2op.make(dst, backend=LightSimBackend())
        seeds = list(range(args.episodes))
        scorer = ScoreL2RPN2020(env, nb_scenario=args.episodes, env_seeds=seeds, agent_seeds=seeds, max_step=args.max_steps)
        agent = GridAgentClient(env.action_space, args.url, args.model, forecast=args.forecast)
        scores, steps, total = scorer.get(agent)
        agent.close()
        for i, (s, n, t) in enumerate(zip(scores, steps, total)):
            print(f"episode {i}: score {s:.4f}, {n}/{t} steps")
        print(f"ScoreL2RPN2020 (Grid2Op {grid2op.__version__}): mean {sum(scores) / len(scores):.4f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
