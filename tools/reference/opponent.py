#!/usr/bin/env python3
"""The opponent of l2rpn_neurips_2020_track1 in real Grid2Op 1.12.6, for grid/tests/opponent.rs:
every scenario played as `env.set_id(scenario); env.reset(seed=k)` (what Grid2Op's Runner and
ScoreL2RPN2020 do with `env_seeds`) for seeds 0-9, by do-nothing and by a reconnecting agent
(the first line out, out of cooldown and not in maintenance, back with `set_line_status` +1):
steps played, and per step with an attack, the line and the attack's remaining duration
(`info["opponent_attack_line"]`, `info["opponent_attack_duration"]`); for the reconnecting
agent also the steps where an action was refused. With NO_OVERFLOW_DISCONNECTION a run lasts
the whole scenario, so later attacks are checked too.

    .venv/bin/python tools/reference/opponent.py     # writes grid/tests/fixtures/opponent.json.bz2
"""
import numpy as np
from _common import make_env, provenance, reconnect_first, write_fixture

ENV = "l2rpn_neurips_2020_track1"
SEEDS = range(10)


def play(env, scenario, seed, agent):
    env.set_id(scenario)
    obs = env.reset(seed=seed)
    name = str(env.chronics_handler.get_id()).rstrip("/").split("/")[-1]
    steps, done, attacks, refused = 0, False, [], []
    while not done:
        act = reconnect_first(env, obs) if agent == "reconnect" else env.action_space({})
        obs, _r, done, info = env.step(act)
        steps += 1
        line = info.get("opponent_attack_line")
        if line is not None and np.any(line):
            attacks.append([steps, int(np.flatnonzero(line)[0]), int(info["opponent_attack_duration"])])
        if info["is_illegal"] or info["is_ambiguous"]:
            refused.append(steps)
    return name, steps, attacks, refused


def main():
    doc = {"provenance": provenance("opponent.py"), "env": ENV, "episodes": []}
    for no_overflow in (False, True):
        env = make_env(ENV)
        if no_overflow:
            p = env.parameters
            p.NO_OVERFLOW_DISCONNECTION = True
            env.change_parameters(p)
        for scenario in range(len(env.chronics_handler.subpaths)):
            for seed in SEEDS:
                for agent in ("do-nothing", "reconnect"):
                    name, steps, attacks, refused = play(env, scenario, seed, agent)
                    doc["episodes"].append({"scenario": name, "seed": seed, "agent": agent, "no_overflow_disconnection": no_overflow,
                                            "steps": steps, "attacks": attacks, "refused": refused})
                    print(name, seed, agent, no_overflow, steps, len(attacks), "attacked steps", len(refused), "refused", flush=True)
    write_fixture("opponent.json.bz2", doc)


if __name__ == "__main__":
    main()
