"""python -m train.ray_eval --address ADDR|local --env data/<env> --split test --agents smaac,greedy

Plays `grid-eval`'s episodes across a Ray cluster: one Ray task per (agent, episode), each the
Rust episode runner of the bindings (`gridagent_py.play_episode`, the code `grid-eval --jobs 1`
runs), then writes grid-eval's report JSON (`--report`) and prints its summary. Scores, steps
and actions are those of `grid-eval --jobs 1`; only the timings differ.

Every node needs the bindings (`./scripts/setup.sh --train`), and the env folder, the model and
the score cache at the same paths as the driver (the same checkout, or a shared filesystem);
tasks run in the driver's working directory.
`--address local` starts a Ray instance on this machine (`--num-cpus`).
"""
import argparse
import json
import os
import sys
import time


def _play(env_dir, agent, episode_json, model_dir, cache_dir, params, cwd):
    """One episode, on whichever node Ray chose, in the driver's folder: relative paths such as
    models/ resolve alike, and the policy finds ONNX Runtime as everywhere (ORT_DYLIB_PATH, else
    the wheel in ./.venv)."""
    import gridagent_py
    os.chdir(cwd)
    return gridagent_py.play_episode(env_dir, agent, episode_json, model_dir=model_dir, cache_dir=cache_dir, params=params)


def parse(argv=None):
    ap = argparse.ArgumentParser(prog="python -m train.ray_eval", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--address", required=True, help="Ray cluster address (`ray start --head` prints it; `auto` finds a local one), or `local`")
    ap.add_argument("--num-cpus", type=int, help="with --address local: CPUs of the local instance (default: all)")
    ap.add_argument("--env", required=True, help="Grid2Op env folder (data/<name>)")
    ap.add_argument("--agents", required=True, help="comma-separated agents, as grid-eval compare --agents")
    ap.add_argument("--model", help="model folder (default: grid-eval's, models/<env> or the model naming this env)")
    ap.add_argument("--split", help="a held-out split of --splits-file (valid, test)")
    ap.add_argument("--splits-file", default="train/splits.json")
    ap.add_argument("--scenarios", help="comma-separated scenarios (without --split; default all)")
    ap.add_argument("--episodes", type=int)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--start", type=int, default=0)
    ap.add_argument("--max-steps", type=int)
    ap.add_argument("--param", action="append", help="Grid2Op parameter override NAME=VALUE (repeatable)")
    ap.add_argument("--cache-dir", default=os.environ.get("GRIDAGENT_CACHE"), help="score reference cache (default $GRIDAGENT_CACHE, else grid-eval's)")
    ap.add_argument("--report", help="write the report JSON here")
    return ap.parse_args(argv)


def evaluate(args):
    """The report document (a dict), as `grid-eval --report` writes it."""
    import gridagent_py
    import ray
    env_dir = os.path.abspath(args.env)
    cache_dir = os.path.abspath(args.cache_dir) if args.cache_dir else None
    model = os.path.abspath(args.model) if args.model else None
    episodes = json.loads(gridagent_py.eval_episodes(
        env_dir, split=args.split, splits_file=args.splits_file, scenarios=args.scenarios.split(",") if args.scenarios else None,
        episodes=args.episodes, seed=args.seed, start=args.start, max_steps=args.max_steps))
    agents = [a.strip() for a in args.agents.split(",") if a.strip()]
    if not agents:
        raise SystemExit("--agents: no agent named")
    if args.address == "local":
        ray.init(num_cpus=args.num_cpus, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=args.address, include_dashboard=False, log_to_driver=False)
    try:
        play = ray.remote(num_cpus=1)(_play)
        t0 = time.time()
        # every agent's episodes at once: the cluster schedules them
        futures = {a: [play.remote(env_dir, a, json.dumps(ep), model, cache_dir, args.param, os.getcwd()) for ep in episodes] for a in agents}
        reports = []
        for a in agents:
            results = ray.get(futures[a])
            mode = f"{a} (in-process, Ray: {len(ray.nodes())} node(s))"
            reports.append(gridagent_py.eval_report(env_dir, a, mode, results, time.time() - t0, model_dir=model))
        nodes = len(ray.nodes())
    finally:
        ray.shutdown()
    name = json.loads(reports[0])["env"]
    return json.loads(gridagent_py.reports_document(name, reports)), nodes


def main(argv=None):
    args = parse(argv)
    doc, nodes = evaluate(args)
    reports = doc.get("agents", [doc])
    print(f"{'agent':<16} {'mean score':>10} {'survival %':>12} {'episodes':>9}   ({nodes} Ray node(s))")
    for r in reports:
        print(f"{r['agent']:<16} {r['mean_score']:>10.2f} {100 * r['mean_survival']:>12.1f} {len(r['episodes']):>9}")
    if args.report:
        with open(args.report, "w") as f:
            json.dump(doc, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
