#!/usr/bin/env python3
"""The multi-area opponent and per-area rules of l2rpn_idf_2023 (grid2op 1.12.6 wheel) in real
Grid2Op 1.12.6 + LightSim2Grid, for grid/tests/opponent.rs: every scenario of the wheel's folder
played as `env.set_id(scenario); env.reset(seed=k)` for seeds 0-5 by do-nothing, with and without
overflow disconnections: steps played and, per attacked step, the lines attacked (one per area
at most, `GeometricOpponentMultiArea`) and `info["opponent_attack_duration"]`. Then `RulesByArea`:
one scripted run where actions touch two substations of different areas (legal) and of one area
(illegal), and two lines of different areas / of one area.

    .venv/bin/python tools/reference/opponent_multi_area.py   # writes grid/tests/fixtures/opponent_multi_area.json.bz2
"""
import numpy as np
from _common import make_env, provenance, write_fixture

ENV = "l2rpn_idf_2023"
SEEDS = range(6)


def play(env, scenario, seed):
    env.set_id(scenario)
    env.reset(seed=seed)
    name = str(env.chronics_handler.get_id()).rstrip("/").split("/")[-1]
    steps, done, attacks = 0, False, []
    while not done:
        _obs, _r, done, info = env.step(env.action_space({}))
        steps += 1
        line = info.get("opponent_attack_line")
        if line is not None and np.any(line):
            attacks.append([steps, [int(x) for x in np.flatnonzero(line)], int(info["opponent_attack_duration"])])
    return name, steps, attacks


def rules_trace(env):
    """Substations / lines of two areas together, then of one area: what RulesByArea allows."""
    cls = type(env)
    env.set_id(0)
    obs = env.reset(seed=0)
    areas = env._game_rules.legal_action.substations_id_by_area
    a0, a1 = list(areas[0]), list(areas[1])
    def keep(s):  # every element on bus 1: affects the substation
        return (int(s), [1] * int(cls.sub_info[s]))

    big0 = [s for s in a0 if cls.sub_info[s] >= 2][:2]
    big1 = [s for s in a1 if cls.sub_info[s] >= 2][:1]
    lines0 = [ln for ln in range(cls.n_line) if cls.line_or_to_subid[ln] in a0][:2]
    lines1 = [ln for ln in range(cls.n_line) if cls.line_or_to_subid[ln] in a1][:1]
    script = {
        1: {"set_bus": {"substations_id": [keep(big0[0]), keep(big1[0])]}},                  # two areas: legal
        5: {"set_bus": {"substations_id": [keep(big0[0]), keep(big0[1])]}},                  # one area: illegal
        9: {"set_line_status": [(int(lines0[0]), -1), (int(lines1[0]), -1)]},               # two areas: legal
        13: {"set_line_status": [(int(lines0[0]), 1), (int(lines0[1]), -1)]},               # one area: illegal
    }
    out = []
    for t in range(1, 16):
        d = script.get(t, {})
        obs, _r, done, info = env.step(env.action_space(d))
        out.append({"step": t, "action": {k: [list(x) for x in v] if isinstance(v, list) else {kk: [list(x) for x in vv] for kk, vv in v.items()} for k, v in d.items()},
                    "is_illegal": bool(info["is_illegal"]), "done": bool(done)})
        if done:
            break
    print("rules:", [(s["step"], s["is_illegal"]) for s in out if s["action"]])
    return out


def main():
    doc = {"provenance": provenance("opponent_multi_area.py"), "env": ENV, "episodes": []}
    for no_overflow in (False, True):
        env = make_env(ENV)
        if no_overflow:
            p = env.parameters
            p.NO_OVERFLOW_DISCONNECTION = True
            env.change_parameters(p)
        for scenario in range(len(env.chronics_handler.subpaths)):
            for seed in SEEDS:
                name, steps, attacks = play(env, scenario, seed)
                doc["episodes"].append({"scenario": name, "seed": seed, "no_overflow_disconnection": no_overflow, "steps": steps, "attacks": attacks})
                print(name, seed, no_overflow, steps, len(attacks), "attacked steps", flush=True)
    doc["rules"] = rules_trace(make_env(ENV))
    write_fixture("opponent_multi_area.json.bz2", doc)


if __name__ == "__main__":
    main()
