"""Where the L2RPN 2020 score can be won on a grid where surviving is easy: single-substation
splits whose losses are below the meshed topology's.

Runs on the bundled simulator through the Python bindings (`./scripts/setup.sh --train`):

    .venv/bin/python tools/analysis/loss_splits.py --env data/l2rpn_wcci_2020

1. scan: at a few times of the training windows (train/splits.json), `simulate` every split of
   each controllable substation (2 .. --max-moved elements on bus 2) and compare its step cost
   (losses x marginal cost) with doing nothing; splits that end the game are skipped.
2. play: the split with the lowest mean cost among those that stay below --safe-rho, applied
   at the first step and kept, plus the reconnection rule, on the validation windows; scored
   against reconnection alone with the same L2RPN 2020 reference runs as grid-eval.
Nothing here reads the test windows.
"""
import argparse
import itertools
import json
import pathlib

import gridagent_py

ROOT = pathlib.Path(__file__).resolve().parents[2]


def splits_of(n, max_moved):
    for k in range(2, min(max_moved, n - 2) + 1):
        for moved in itertools.combinations(range(1, n), k):
            yield [2 if i in moved else 1 for i in range(n)]


def play(env, window, first_action):
    """`first_action`, then the agents' reconnection rule (in Rust) to the end of the window;
    the episode's L2RPN costs as the Rust env recorded them."""
    env.reset(window["scenario"], seed=window["seed"], start=window["start"], max_steps=window["max_steps"],
              stress=window["stress"])
    action = json.dumps(first_action)
    while True:
        _, _, done, _ = env.step(action)
        if done:
            return json.loads(env.episode_costs_json())
        action = env.reconnection()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--env", default="data/l2rpn_wcci_2020")
    ap.add_argument("--times", default="50,400,800,1200,1600", help="scan times (steps from the start of the scenario)")
    ap.add_argument("--max-moved", type=int, default=3)
    ap.add_argument("--safe-rho", type=float, default=0.9)
    args = ap.parse_args()
    env_dir = str(ROOT / args.env) if not pathlib.Path(args.env).is_absolute() else args.env
    name = pathlib.Path(env_dir).name
    split = json.loads(gridagent_py.split(str(ROOT / "train/splits.json"), name))
    env = gridagent_py.Env(env_dir)
    scenario = split["train"]["scenarios"][0]
    times = [int(t) for t in args.times.split(",")]
    # controllable substations and their sizes from the committed model's goal space
    model = json.loads((ROOT / "models" / name / "model.json").read_text())
    goal = model["goal"]
    ends = goal["offsets"] + [goal["dim"]]
    subs = [(s, ends[i + 1] - ends[i] + 1) for i, s in enumerate(goal["subs"])]
    results = {}
    for t in times:
        env.reset(scenario, seed=0, start=t, stress=1.0)
        _, _, base, done, _ = env.simulate("{}")
        for sub, n in subs:
            for buses in splits_of(n, args.max_moved):
                obs, _, cost, done, _ = env.simulate(json.dumps({"set_bus": {"substations_id": [[sub, buses]]}}))
                if done:
                    continue
                key = (sub, tuple(buses))
                results.setdefault(key, []).append(((cost - base) / base, max(json.loads(obs)["rho"])))
    full = {k: v for k, v in results.items() if len(v) == len(times)}
    ranked = sorted(full.items(), key=lambda kv: sum(r for r, _ in kv[1]) / len(times))
    cheaper = sum(1 for _, v in full.items() if sum(r for r, _ in v) < 0)
    print(f"{name}: {len(full)} splits valid at all {len(times)} scan times (stress 1.0), {cheaper} cheaper on average than doing nothing")
    for (sub, buses), v in ranked[:5]:
        print(f"  substation {sub} {list(buses)}: step cost {100 * sum(r for r, _ in v) / len(v):+.2f} % on average, max rho up to {max(m for _, m in v):.3f}")
    safe = [kv for kv in ranked if max(m for _, m in kv[1]) < args.safe_rho]
    if not safe:
        print(f"no split is cheaper and below max rho {args.safe_rho}")
        return
    (sub, buses), _ = safe[0]
    split_action = {"set_bus": {"substations_id": [[sub, list(buses)]]}}
    print(f"kept from the first step: substation {sub} {list(buses)}")
    for w in split["valid"]:
        ref = gridagent_py.score_reference(env_dir, w["scenario"], seed=w["seed"], start=w["start"], max_steps=w["max_steps"], stress=w["stress"])
        a = play(env, w, split_action)
        b = play(env, w, {})
        print(f"  valid seed {w['seed']} stress {w['stress']}: split + reconnect {gridagent_py.l2rpn_score(ref, json.dumps(a)):6.2f} "
              f"({a['steps_played']} steps), reconnect {gridagent_py.l2rpn_score(ref, json.dumps(b)):6.2f} ({b['steps_played']} steps)")


if __name__ == "__main__":
    main()
