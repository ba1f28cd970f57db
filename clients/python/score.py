#!/usr/bin/env python3
"""Grid2Op's own ScoreL2RPN2020 for a grid-agent server, computed by real Grid2Op (its
Runner plays the episodes, this client asks the server for every action).

    python clients/python/score.py --env data/l2rpn_wcci_2020 --episodes 1 --url http://127.0.0.1:8080
    python clients/python/score.py --env data/l2rpn_wcci_2020_generated --split test --json scores.json

With --split, the episodes are the split's of train/splits.json (its scenarios, whole, with its
seeds), as `grid-eval --split` plays them; `grid-eval --maintenance-dir` (with the schedules of
tools/reference/freeze_maintenance.py) then replays the maintenance Grid2Op draws here.

The env folder is copied to a temporary directory first: ScoreL2RPN2020 writes its
reference statistics next to the data, keyed by scenario. Episodes that meet a scenario again
(`--episodes 10` of the one april_000, a split that holds each week out with two seeds) are
scored in rounds of distinct scenarios, each by its own ScoreL2RPN2020 on a fresh copy.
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
from gridagent_client import GridAgentClient  # noqa: E402
from lightsim2grid import LightSimBackend  # noqa: E402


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
    name = pathlib.Path(args.env).name
    if args.split:
        # only the split's scenarios, each held out as often as the others (episode_order)
        entries = episode_order(json.loads(pathlib.Path(args.splits_file).read_text())[name][args.split])
        keep = sorted({e["scenario"] for e in entries})
    else:
        keep = sorted(p.name for p in (pathlib.Path(args.env) / "chronics").iterdir() if p.is_dir())
        # Grid2Op's runner plays scenario i mod n for episode i, in name order, with seed i
        entries = [{"scenario": keep[i % len(keep)], "seed": i} for i in range(args.episodes)]
    rows = []
    # ScoreL2RPN2020 keys its reference runs by scenario: a scenario met twice in one scorer
    # overwrites its first reference. So the episodes go in rounds of distinct scenarios, each
    # round scored by its own ScoreL2RPN2020 on a fresh copy of the env folder.
    n = len(keep)
    for r in range(0, len(entries), n):
        rows += score_round(args, name, entries[r:r + n])
    scores = [row["score"] for row in rows]
    print(f"ScoreL2RPN2020 (Grid2Op {grid2op.__version__}): mean {sum(scores) / len(scores):.4f} over {len(rows)} episodes")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps({"grid2op": grid2op.__version__, "mean_score": sum(scores) / len(scores), "episodes": rows}, indent=1))


def score_round(args, name, entries):
    """One ScoreL2RPN2020 over `entries` (distinct scenarios, in name order from the first)."""
    tmp = tempfile.mkdtemp()
    try:
        dst = os.path.join(tmp, name)
        used = {e["scenario"] for e in entries}
        # only this round's scenarios: the runner plays the folder's first len(entries) in name order
        shutil.copytree(args.env, dst, ignore=lambda d, files: [f for f in files if pathlib.Path(d).name == "chronics" and f not in used])
        seeds = [int(e["seed"]) for e in entries]
        env = grid2op.make(dst, backend=LightSimBackend())
        scorer = ScoreL2RPN2020(env, nb_scenario=len(seeds), env_seeds=seeds, agent_seeds=seeds, max_step=args.max_steps)
        agent = GridAgentClient(env.action_space, args.url, args.model, forecast=args.forecast)
        scores, steps, total = scorer.get(agent)
        agent.close()
        env.close()
        rows = []
        for e, sc, played, t in zip(entries, scores, steps, total, strict=False):
            print(f"episode {e['scenario']} (seed {e['seed']}): score {sc:.4f}, {played}/{t} steps", flush=True)
            rows.append({"scenario": e["scenario"], "seed": int(e["seed"]), "score": float(sc), "steps_played": int(played), "max_steps": int(t)})
        return rows
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
