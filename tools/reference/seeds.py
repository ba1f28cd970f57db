#!/usr/bin/env python3
"""What a seed means in real Grid2Op 1.12.6, for the seed-parity tests (grid/tests/seeds.rs):
for whole scenarios played as `env.set_id(scenario); env.reset(seed=k)` (what grid2op's Runner
and ScoreL2RPN2020 do with `env_seeds`), the random maintenance drawn (per line, the steps in
maintenance as [start, end) runs) and the steps do-nothing survives.

    .venv/bin/python tools/reference/seeds.py     # writes grid/tests/fixtures/seeds.json.bz2
"""
import bz2
import json

import numpy as np
from _common import FIXTURES, make_env, provenance, reconnect_first
from generated import scenario_ids

CASES = {
    # do-nothing and the reconnecting agent on Scenario_april_000, seeds 0-19
    "l2rpn_wcci_2020": [("Scenario_april_000", s, True) for s in range(20)],
    # generated scenarios: maintenance only (a validation and a test seed, a large one)
    "l2rpn_wcci_2020_generated": [("Scenario_2012-06-13_s1141", 100, False), ("Scenario_2012-06-07_s1040", 0, False),
                                  ("Scenario_2012-07-23_s1151", 3, False), ("Scenario_2012-08-24_s1159", 2147483647, False)],
}


def runs(col):
    """[start, end) runs of True in a boolean column."""
    out, start = [], None
    for i, v in enumerate(col):
        if v and start is None:
            start = i
        if not v and start is not None:
            out.append([start, i])
            start = None
    if start is not None:
        out.append([start, len(col)])
    return out


def play_out(env, obs, reconnect):
    done, steps = False, 0
    while not done:
        act = reconnect_first(env, obs) if reconnect else env.action_space({})
        obs, _r, done, _info = env.step(act)
        steps += 1
    return steps


def main():
    doc = {"provenance": provenance("seeds.py"), "episodes": []}
    for env_name, cases in CASES.items():
        env = make_env(env_name)
        ids = scenario_ids(env)
        for scenario, seed, play in cases:
            env.set_id(ids.index(scenario))
            obs = env.reset(seed=seed)
            m = np.asarray(env.chronics_handler.real_data.data.maintenance, dtype=bool)
            maint = {type(env).name_line[ln]: runs(m[:, ln]) for ln in range(m.shape[1]) if m[:, ln].any()}
            entry = {"env": env_name, "scenario": scenario, "seed": seed, "maintenance": maint}
            if play:
                entry["do_nothing_steps"] = play_out(env, obs, reconnect=False)
                env.set_id(ids.index(scenario))
                entry["reconnect_steps"] = play_out(env, env.reset(seed=seed), reconnect=True)
            doc["episodes"].append(entry)
            print(env_name, scenario, seed, sum(len(v) for v in maint.values()), "maintenance runs", entry.get("do_nothing_steps", ""), entry.get("reconnect_steps", ""), flush=True)
    with bz2.open(FIXTURES / "seeds.json.bz2", "wt") as f:
        json.dump(doc, f)


if __name__ == "__main__":
    main()
