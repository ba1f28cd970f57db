#!/usr/bin/env python3
"""Grid2Op's own ScoreL2RPN2020 for a grid-agent server, computed by real Grid2Op (its
Runner plays the episodes, this client asks the server for every action).

    python clients/python/score.py --env data/l2rpn_wcci_2020 --episodes 1 --url http://127.0.0.1:8080
    python clients/python/score.py --env data/l2rpn_wcci_2020_generated --split test --json scores.json

With --split, the episodes are the split's of train/splits.json (its scenarios, whole, with its
seeds), as `grid-eval --split` plays them; `grid-eval --maintenance-dir` (with the schedules of
tools/reference/freeze_maintenance.py) then replays the maintenance Grid2Op draws here.

The env folder is copied to a temporary directory first: ScoreL2RPN2020 writes its
reference statistics next to the data.
"""
import argparse
import json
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


def episode_order(entries):
    """A split's entries in the order Grid2Op's runner plays them (see main); a scenario held out
    several times must be held out as often as every other one."""
    by = {}
    for e in entries:
        by.setdefault(e["scenario"], []).append(e)
    names = sorted(by)
    rounds = {len(v) for v in by.values()}
    if len(rounds) != 1:
        raise SystemExit(f"error: the split repeats its scenarios unevenly ({sorted(rounds)} times): Grid2Op's runner cannot play it in order")
    return [by[n][r] for r in range(rounds.pop()) for n in names]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", required=True)
    ap.add_argument("--episodes", type=int, default=1)
    ap.add_argument("--max-steps", type=int, default=-1)
    ap.add_argument("--url", default="http://127.0.0.1:8080")
    ap.add_argument("--model")
    ap.add_argument("--forecast", action="store_true", help="send the horizon-1 forecast with every observation")
    ap.add_argument("--split", help="play this split of --splits-file instead of the first --episodes scenarios")
    ap.add_argument("--splits-file", default=str(pathlib.Path(__file__).resolve().parents[2] / "train/splits.json"))
    ap.add_argument("--json", help="write the per-episode scores here")
    args = ap.parse_args()
    tmp = tempfile.mkdtemp()
    try:
        name = pathlib.Path(args.env).name
        dst = os.path.join(tmp, name)
        if args.split:
            # only the split's scenarios; Grid2Op's runner plays them in name order and, for more
            # episodes than scenarios, round after round: episode i is scenario i mod n with the
            # seed of that scenario's (i div n)-th entry
            entries = episode_order(json.loads(pathlib.Path(args.splits_file).read_text())[name][args.split])
            keep = {e["scenario"] for e in entries}
            shutil.copytree(args.env, dst, ignore=lambda d, files: [f for f in files if d.endswith("chronics") and f not in keep])
            seeds = [int(e["seed"]) for e in entries]
            names = [e["scenario"] for e in entries]
        else:
            shutil.copytree(args.env, dst)
            seeds = list(range(args.episodes))
            names = None
        env = grid2op.make(dst, backend=LightSimBackend())
        scorer = ScoreL2RPN2020(env, nb_scenario=len(seeds), env_seeds=seeds, agent_seeds=seeds, max_step=args.max_steps)
        agent = GridAgentClient(env.action_space, args.url, args.model, forecast=args.forecast)
        scores, steps, total = scorer.get(agent)
        agent.close()
        rows = []
        for i, (s, n, t) in enumerate(zip(scores, steps, total)):
            label = names[i] if names else str(i)
            print(f"episode {label} (seed {seeds[i]}): score {s:.4f}, {n}/{t} steps")
            rows.append({"scenario": label, "seed": seeds[i], "score": float(s), "steps_played": int(n), "max_steps": int(t)})
        print(f"ScoreL2RPN2020 (Grid2Op {grid2op.__version__}): mean {sum(scores) / len(scores):.4f}")
        if args.json:
            pathlib.Path(args.json).write_text(json.dumps({"grid2op": grid2op.__version__, "mean_score": sum(scores) / len(scores), "episodes": rows}, indent=1))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
