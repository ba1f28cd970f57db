#!/usr/bin/env python3
"""Reference power-flow fixtures from real Grid2Op + LightSim2Grid.

For every bundled env this writes grid/tests/fixtures/powerflow_<env>.json.bz2 with
  * "structure": element names and order, sub_info, *_to_subid, *_to_sub_pos, *_pos_topo_vect,
    dim_topo and the thermal limits as Grid2Op builds them, plus LightSim2Grid's branch
    admittances (yac_11..22, ydc) so the Rust model can be checked before any power flow;
  * "cases": power-flow inputs (topology, load p/q, generator p and voltage set-points) and
    LightSim2Grid's results, or the fact that it failed:
      - the first STEPS do-nothing steps of every chronic (seed 0),
      - SPLITS random bus splits of one substation, LINES single-line disconnections and a few
        double ones, on states drawn from the chronics; islands and isolated elements included,
      - a DC power flow on a few of the states.

    .venv/bin/python tools/reference/powerflow.py [--steps 50] [--splits 20] [--lines 6]
"""
import argparse

import numpy as np
from _common import ENVS, ints, make_env, num, provenance, write_fixture


def structure(env):
    cls = type(env)
    g = env.backend._grid
    branches = []
    for container in (g.get_lines(), g.get_trafos()):
        for el in container:
            branches.append({
                "name": el.name,
                "yac": [[el.yac_11.real, el.yac_11.imag], [el.yac_12.real, el.yac_12.imag],
                        [el.yac_21.real, el.yac_21.imag], [el.yac_22.real, el.yac_22.imag]],
                "ydc": [el.ydc_11.real, el.ydc_12.real, el.ydc_21.real, el.ydc_22.real],
            })
    shunts = [{"bus": int(s.bus_id), "target_p_mw": s.target_p_mw, "target_q_mvar": s.target_q_mvar,
               "connected": bool(s.connected)} for s in g.get_shunts()]
    return {
        "n_sub": int(cls.n_sub),
        "name_sub": list(map(str, cls.name_sub)),
        "name_line": list(map(str, cls.name_line)),
        "name_gen": list(map(str, cls.name_gen)),
        "name_load": list(map(str, cls.name_load)),
        "sub_info": ints(cls.sub_info),
        "dim_topo": int(cls.dim_topo),
        "load_to_subid": ints(cls.load_to_subid),
        "gen_to_subid": ints(cls.gen_to_subid),
        "line_or_to_subid": ints(cls.line_or_to_subid),
        "line_ex_to_subid": ints(cls.line_ex_to_subid),
        "load_to_sub_pos": ints(cls.load_to_sub_pos),
        "gen_to_sub_pos": ints(cls.gen_to_sub_pos),
        "line_or_to_sub_pos": ints(cls.line_or_to_sub_pos),
        "line_ex_to_sub_pos": ints(cls.line_ex_to_sub_pos),
        "load_pos_topo_vect": ints(cls.load_pos_topo_vect),
        "gen_pos_topo_vect": ints(cls.gen_pos_topo_vect),
        "line_or_pos_topo_vect": ints(cls.line_or_pos_topo_vect),
        "line_ex_pos_topo_vect": ints(cls.line_ex_pos_topo_vect),
        "thermal_limit": num(env.get_thermal_limit()),
        "gen_pmax": num(cls.gen_pmax),
        "gen_pmin": num(cls.gen_pmin),
        "gen_type": list(map(str, cls.gen_type)),
        "gen_redispatchable": [bool(x) for x in cls.gen_redispatchable],
        "gen_max_ramp_up": num(cls.gen_max_ramp_up),
        "gen_max_ramp_down": num(cls.gen_max_ramp_down),
        "gen_cost_per_MW": num(cls.gen_cost_per_MW),
        "slack_gen": [int(i) for i, el in enumerate(g.get_generators()) if el.is_slack],
        "branches": branches,
        "shunts": shunts,
    }


def inputs_of(backend):
    """What the power flow is asked to solve, read back from LightSim2Grid's own model."""
    g = backend._grid
    gens = list(g.get_generators())
    loads = list(g.get_loads())
    return {
        "topo_vect": ints(backend.get_topo_vect()),
        "load_p": num([el.target_p_mw for el in loads]),
        "load_q": num([el.target_q_mvar for el in loads]),
        "gen_p": num([el.target_p_mw for el in gens]),
        "gen_v_pu": num([el.target_vm_pu for el in gens]),
    }


def results_of(backend):
    gp, gq, gv = backend.generators_info()
    lp, lq, lv = backend.loads_info()
    p_or, q_or, v_or, a_or = backend.lines_or_info()
    p_ex, q_ex, v_ex, a_ex = backend.lines_ex_info()
    th_or, th_ex, th_load, th_gen = backend.get_theta()[:4]
    rho = a_or / backend.get_thermal_limit()
    return {
        "gen_p": num(gp), "gen_q": num(gq), "gen_v": num(gv),
        "load_p": num(lp), "load_q": num(lq), "load_v": num(lv),
        "p_or": num(p_or), "q_or": num(q_or), "v_or": num(v_or), "a_or": num(a_or),
        "p_ex": num(p_ex), "q_ex": num(q_ex), "v_ex": num(v_ex), "a_ex": num(a_ex),
        "theta_or": num(th_or), "theta_ex": num(th_ex), "theta_gen": num(th_gen), "theta_load": num(th_load),
        "rho": num(rho),
    }


def solve(env, base_backend, action, kind, label, is_dc=False):
    bk = base_backend.copy()
    if action is not None:
        bk_act = env._backend_action_class()
        bk_act += action
        bk.apply_action(bk_act)
    case = {"kind": kind, "label": label, "dc": is_dc}
    case["input"] = inputs_of(bk)
    res = bk.runpf(is_dc=is_dc)
    conv, exc = res if isinstance(res, tuple) else (res, None)
    case["converged"] = bool(conv)
    if conv:
        case["output"] = results_of(bk)
    else:
        case["error"] = str(exc)
    return case


def random_split(env, rng, sub):
    cls = type(env)
    n = int(cls.sub_info[sub])
    while True:
        buses = rng.integers(1, 3, size=n)
        buses[0] = 1
        if (buses == 2).any():
            return buses


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--splits", type=int, default=20)
    ap.add_argument("--lines", type=int, default=6)
    ap.add_argument("--envs", default=",".join(ENVS))
    args = ap.parse_args()
    for name in args.envs.split(","):
        env = make_env(name)
        rng = np.random.default_rng(0)
        cls = type(env)
        cases = []
        n_chronics = len(env.chronics_handler.subpaths)
        base_states = []  # (chronic, step, backend copy) to split from
        for chronic in range(n_chronics):
            env.set_id(chronic)
            obs = env.reset(seed=0)
            label_chronic = str(env.chronics_handler.get_id()).rstrip("/").split("/")[-1]
            for step in range(args.steps):
                case = solve(env, env.backend, None, "do_nothing", f"{label_chronic}@{step}")
                cases.append(case)
                if step in (0, args.steps // 2):
                    base_states.append((f"{label_chronic}@{step}", env.backend.copy()))
                obs, _, done, _ = env.step(env.action_space())
                if done:
                    break
        # bus splits, line disconnections and DC flows on states drawn from the chronics
        big_subs = [s for s in range(cls.n_sub) if cls.sub_info[s] >= 3]
        for _ in range(args.splits):
            label, bk = base_states[rng.integers(len(base_states))]
            sub = int(rng.choice(big_subs))
            buses = random_split(env, rng, sub)
            act = env.action_space({"set_bus": {"substations_id": [(sub, buses)]}})
            cases.append(solve(env, bk, act, "bus_split", f"{label} sub {sub} -> {ints(buses)}"))
        lines = rng.permutation(cls.n_line)
        for i in range(min(args.lines, cls.n_line)):
            label, bk = base_states[rng.integers(len(base_states))]
            line = int(lines[i])
            act = env.action_space({"set_line_status": [(line, -1)]})
            cases.append(solve(env, bk, act, "line_out", f"{label} line {line} out"))
        # every line, one at a time, from the first state: finds the radial ones (islands)
        label, bk = base_states[0]
        for line in range(cls.n_line):
            if cls.n_line > 20 and line % 4:
                continue
            act = env.action_space({"set_line_status": [(line, -1)]})
            cases.append(solve(env, bk, act, "line_out", f"{label} line {line} out"))
        for _ in range(3):
            label, bk = base_states[rng.integers(len(base_states))]
            pair = rng.choice(cls.n_line, size=2, replace=False)
            act = env.action_space({"set_line_status": [(int(pair[0]), -1), (int(pair[1]), -1)]})
            cases.append(solve(env, bk, act, "lines_out", f"{label} lines {ints(pair)} out"))
        # a split whose bus 2 only holds one load: an isolated load
        load = int(rng.integers(cls.n_load))
        sub = int(cls.load_to_subid[load])
        buses = np.ones(cls.sub_info[sub], dtype=int)
        buses[cls.load_to_sub_pos[load]] = 2
        act = env.action_space({"set_bus": {"substations_id": [(sub, buses)]}})
        cases.append(solve(env, base_states[0][1], act, "bus_split", f"{base_states[0][0]} isolate load {load}"))
        # DC flows
        for label, bk in base_states[:4]:
            cases.append(solve(env, bk, None, "dc", f"{label} dc", is_dc=True))
        n_fail = sum(not c["converged"] for c in cases)
        print(f"{name}: {len(cases)} cases, {n_fail} where LightSim2Grid fails")
        write_fixture(f"powerflow_{name}.json.bz2", {
            "env": name,
            "provenance": provenance("powerflow.py"),
            "structure": structure(env),
            "cases": cases,
        })


if __name__ == "__main__":
    main()
