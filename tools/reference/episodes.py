#!/usr/bin/env python3
"""Reference episodes from real Grid2Op 1.12.6 + LightSim2Grid, for the Rust env tests.

Writes grid/tests/fixtures/:
  * episodes_<env>.json.bz2 — do-nothing on every chronic (seed 0): steps played and rho per
    step; for scenarios with random maintenance, the schedule Grid2Op drew is exported to
    maintenance_<env>_<scenario>_seed0.csv.bz2 (written when the seed-equal draw did not exist yet; the
    Rust test replays that schedule);
  * traces_<env>.json.bz2 — scripted action sequences: per step the info flags, cooldowns,
    line status, topology, overflow counters, rho and done;
  * obs_json_<env>.json.bz2 — a few `obs.to_json()` dicts;
  * score_l2rpn_wcci_2020.json.bz2 — ScoreL2RPN2020 of do-nothing and of the reconnect agent
    on Scenario_april_000 (seed 0), with the reference runs' per-step costs.

    .venv/bin/python tools/reference/episodes.py
"""
import bz2
import io
import os
import shutil
import tempfile

import grid2op
import numpy as np
from _common import DATA, FIXTURES, ints, make_env, num, provenance, write_fixture
from lightsim2grid import LightSimBackend

EPISODE_ENVS = ["rte_case5_example", "l2rpn_case14_sandbox", "l2rpn_wcci_2020"]


def scenario_name(env):
    return str(env.chronics_handler.get_id()).rstrip("/").split("/")[-1]


def export_maintenance(env, name, scen):
    data = env.chronics_handler.real_data.data
    maint = getattr(data, "maintenance", None)
    if maint is None or not os.path.exists(os.path.join(str(env.chronics_handler.get_id()), "maintenance_meta.json")):
        return None
    arr = np.asarray(maint).astype(int)
    buf = io.StringIO()
    buf.write(";".join(type(env).name_line) + "\n")
    for row in arr:
        buf.write(";".join(str(int(v)) for v in row) + "\n")
    fname = f"maintenance_{name}_{scen}_seed0.csv.bz2"
    with bz2.open(FIXTURES / fname, "wt") as f:
        f.write(buf.getvalue())
    return fname


def do_nothing_runs(name):
    env = make_env(name)
    runs = []
    for i in range(len(env.chronics_handler.subpaths)):
        env.set_id(i)
        obs = env.reset(seed=0)
        scen = scenario_name(env)
        maint_file = export_maintenance(env, name, scen)
        rho = [num(obs.rho, 7)]
        steps = 0
        reason = None
        while True:
            obs, _, done, info = env.step(env.action_space({}))
            steps += 1
            if done:
                if info["exception"]:
                    reason = str(info["exception"][0])[:200]
                else:
                    rho.append(num(obs.rho, 7))
                break
            rho.append(num(obs.rho, 7))
        runs.append({"scenario": scen, "seed": 0, "steps_played": steps, "max_steps": int(env.max_episode_duration()),
                     "game_over": reason, "maintenance_file": maint_file, "rho": rho})
        print(f"{name} {scen}: {steps} steps ({reason})")
    return runs


def record(obs, info, done, step, act_dict):
    r = {
        "step": step,
        "action": act_dict,
        "done": bool(done),
        "is_illegal": bool(info.get("is_illegal", False)),
        "is_ambiguous": bool(info.get("is_ambiguous", False)),
        "disc_lines": ints(info["disc_lines"]) if info.get("disc_lines") is not None else None,
        "exception": [str(e)[:160] for e in info.get("exception", [])],
    }
    if not done or not info.get("exception"):
        r.update({
            "line_status": [bool(x) for x in obs.line_status],
            "topo_vect": ints(obs.topo_vect),
            "time_before_cooldown_line": ints(obs.time_before_cooldown_line),
            "time_before_cooldown_sub": ints(obs.time_before_cooldown_sub),
            "timestep_overflow": ints(obs.timestep_overflow),
            "time_next_maintenance": ints(obs.time_next_maintenance),
            "duration_next_maintenance": ints(obs.duration_next_maintenance),
            "rho": num(obs.rho, 7),
        })
    return r


def candidate_splits(n):
    """Bus splits of a substation of n elements, first element kept on bus 1."""
    out = []
    half = [1] * ((n + 1) // 2) + [2] * (n // 2)
    out.append(half)
    out.append([1 if i % 2 == 0 else 2 for i in range(n)])
    for a in range(1, n):
        for b in range(a + 1, n):
            v = [1] * n
            v[a] = 2
            v[b] = 2
            out.append(v)
    return out


def safe_splits(env, obs, count=2):
    """(sub, buses) splits that `obs.simulate` survives, on different substations."""
    cls = type(env)
    found = []
    for sub in range(cls.n_sub):
        if cls.sub_info[sub] < 4:
            continue
        for buses in candidate_splits(int(cls.sub_info[sub])):
            act = env.action_space({"set_bus": {"substations_id": [(sub, buses)]}})
            _, _, done, info = obs.simulate(act)
            if not done and not info["is_illegal"]:
                found.append((sub, buses))
                break
        if len(found) == count:
            return found
    raise RuntimeError("no safe split")


def trace(name, script, steps, params=None, chronic=0):
    env = make_env(name)
    if params:
        p = env.parameters
        for k, v in params.items():
            setattr(p, k, v)
        env.change_parameters(p)
    env.set_id(chronic)
    obs = env.reset(seed=0)
    out = {"params_override": params or {}, "chronic": scenario_name(env), "seed": 0, "steps": []}
    out["maintenance_file"] = export_maintenance(env, name, scenario_name(env))
    for t in range(1, steps + 1):
        d = script.get(t, {})
        act = env.action_space(d)
        obs, _, done, info = env.step(act)
        out["steps"].append(record(obs, info, done, t, d))
        if done:
            break
    print(f"trace {name}: {len(out['steps'])} steps, illegal at {[s['step'] for s in out['steps'] if s['is_illegal']]}, "
          f"ambiguous at {[s['step'] for s in out['steps'] if s['is_ambiguous']]}")
    return out


def traces(name, chronic=0):
    env = make_env(name)
    cls = type(env)
    n_line = cls.n_line
    env.set_id(chronic)
    obs0 = env.reset(seed=0)
    (sub_a, split_a), (sub_b, split_b) = safe_splits(env, obs0)
    # a line away from sub_a whose disconnection obs.simulate survives
    line = next(ln for ln in range(n_line) if cls.line_or_to_subid[ln] not in (sub_a, sub_b) and cls.line_ex_to_subid[ln] not in (sub_a, sub_b)
                and not obs0.simulate(env.action_space({"set_line_status": [(ln, -1)]}))[2])
    lname = cls.name_line[line]
    load0 = 0
    load_sub = int(cls.load_to_subid[load0])
    iso = [1] * int(cls.sub_info[load_sub])
    iso[int(cls.load_to_sub_pos[load0])] = 2
    script = {
        1: {"set_bus": {"substations_id": [(sub_a, split_a)]}},
        2: {"set_bus": {"substations_id": [(sub_a, [1] * int(cls.sub_info[sub_a]))]}},        # sub in cooldown
        3: {"set_bus": {"substations_id": [(sub_b, split_b)]},
            "set_line_status": [(line, -1)]},                                                   # sub + line: ok if allowed
        4: {"set_bus": {"substations_id": [(sub_b, [1] * int(cls.sub_info[sub_b])),
                                           (sub_a, [1] * int(cls.sub_info[sub_a]))]}},           # two subs
        5: {"set_line_status": [(lname, 1)]},                                                   # reconnect in cooldown
        6: {"set_bus": {"lines_or_id": [(0, 2)]}, "change_bus": {"lines_or_id": [0]}},          # ambiguous
        8: {"change_line_status": [line]},                                                      # maybe still in cooldown
        12: {"set_line_status": [(line, 1)]},
        14: {"set_bus": {"substations_id": [(sub_a, [1] * int(cls.sub_info[sub_a]))]}},
        16: {"set_line_status": [(line, -1)]},
        18: {"set_bus": {"lines_or_id": [(line, 2)]}},                                          # reconnect via set_bus
        30: {"set_bus": {"substations_id": [(load_sub, iso)]}},                                 # isolates load 0: game over
    }
    return [
        trace(name, script, 40, chronic=chronic),
        trace(name, script, 40, chronic=chronic, params={"NB_TIMESTEP_COOLDOWN_SUB": 2, "NB_TIMESTEP_COOLDOWN_LINE": 2,
                                                          "NB_TIMESTEP_RECONNECTION": 5, "MAX_SUB_CHANGED": 2,
                                                          "NB_TIMESTEP_OVERFLOW_ALLOWED": 1}),
    ]


def maintenance_trace():
    """l2rpn_wcci_2020 seed 0 draws a maintenance of line 27 from step 684: reconnect it during
    and after."""
    env = make_env("l2rpn_wcci_2020")
    env.set_id(0)
    obs = env.reset(seed=0)
    out = {"params_override": {}, "chronic": scenario_name(env), "seed": 0, "steps": [],
           "maintenance_file": export_maintenance(env, "l2rpn_wcci_2020", scenario_name(env))}
    start = int(obs.time_next_maintenance[27])
    dur = int(obs.duration_next_maintenance[27])
    script = {start + 2: {"set_line_status": [(27, 1)]}, start + dur + 1: {"set_line_status": [(27, 1)]},
              start + dur + 3: {"set_line_status": [(27, 1)]}}
    for t in range(1, start + dur + 6):
        d = script.get(t, {})
        obs, _, done, info = env.step(env.action_space(d))
        if t >= start - 2:
            out["steps"].append(record(obs, info, done, t, d))
        if done:
            break
    print(f"maintenance trace: line 27 from {start} for {dur} steps, {len(out['steps'])} steps recorded")
    return out


def obs_json(name):
    env = make_env(name)
    env.set_id(0)
    obs = env.reset(seed=0)
    res = [obs.to_json()]
    (sub, split), _ = safe_splits(env, obs)
    obs, *_ = env.step(env.action_space({"set_bus": {"substations_id": [(sub, split)]}}))
    res.append(obs.to_json())
    obs, *_ = env.step(env.action_space({"set_line_status": [(1, -1)]}))
    res.append(obs.to_json())
    return res


def simulate_fixture(name):
    """obs.simulate of a few actions from a few states (do-nothing played up to each)."""
    env = make_env(name)
    cls = type(env)
    env.set_id(0)
    obs = env.reset(seed=0)
    maint_file = export_maintenance(env, name, scenario_name(env))
    (sub_a, split_a), (sub_b, split_b) = safe_splits(env, obs)
    line = next(ln for ln in range(cls.n_line) if not obs.simulate(env.action_space({"set_line_status": [(ln, -1)]}))[2])
    actions = [
        {},
        {"set_bus": {"substations_id": [(sub_a, split_a)]}},
        {"set_line_status": [(line, -1)]},
        {"set_bus": {"substations_id": [(sub_a, split_a), (sub_b, split_b)]}},
        {"set_line_status": [(line, 1)]},
        {"set_bus": {"lines_or_id": [(0, 2)]}, "change_bus": {"lines_or_id": [0]}},
    ]
    stops = [0, 3, 10]
    if name == "l2rpn_wcci_2020":
        stops.append(int(obs.time_next_maintenance[27]) - 1)  # line 27's maintenance starts next step
        stops.append(int(obs.time_next_maintenance[27]) + 2)  # and goes on
    out = {"scenario": scenario_name(env), "seed": 0, "maintenance_file": maint_file, "cases": []}
    step = 0
    for stop in stops:
        while step < stop:
            obs, _, done, _ = env.step(env.action_space({}))
            step += 1
            assert not done
        for d in actions:
            sim, _, done, info = obs.simulate(env.action_space(d))
            case = {"step": step, "action": d, "done": bool(done), "is_illegal": bool(info["is_illegal"]),
                    "is_ambiguous": bool(info["is_ambiguous"])}
            if not done:
                case.update({"rho": num(sim.rho, 7), "topo_vect": ints(sim.topo_vect), "line_status": [bool(x) for x in sim.line_status],
                             "time_before_cooldown_line": ints(sim.time_before_cooldown_line),
                             "time_before_cooldown_sub": ints(sim.time_before_cooldown_sub),
                             "time_next_maintenance": ints(sim.time_next_maintenance),
                             "duration_next_maintenance": ints(sim.duration_next_maintenance),
                             "timestep_overflow": ints(sim.timestep_overflow),
                             "gen_p": num(sim.gen_p, 8), "load_p": num(sim.load_p, 8)})
            out["cases"].append(case)
    print(f"simulate {name}: {len(out['cases'])} cases")
    return out


def score_fixture():
    from grid2op.Agent import DoNothingAgent, RecoPowerlineAgent
    from grid2op.utils import ScoreL2RPN2020
    from grid2op.utils.underlying_statistics import EpisodeStatistics
    tmp = tempfile.mkdtemp()
    try:
        shutil.copytree(DATA / "l2rpn_wcci_2020", os.path.join(tmp, "l2rpn_wcci_2020"))
        env = grid2op.make(os.path.join(tmp, "l2rpn_wcci_2020"), backend=LightSimBackend())
        sc = ScoreL2RPN2020(env, nb_scenario=1, env_seeds=[0], agent_seeds=[0])
        reco, reco_steps, total = sc.get(RecoPowerlineAgent(env.action_space))
        dn, dn_steps, _ = sc.get(DoNothingAgent(env.action_space))
        s_dn, _ = sc.stat_dn.get(EpisodeStatistics.SCORES)
        s_rp, _ = sc.stat_no_overflow_rp.get(EpisodeStatistics.SCORES)
        lp, _ = sc.stat_no_overflow_rp.get("load_p")
        out = {
            "scenario": "Scenario_april_000", "seed": 0,
            "reconnect": {"score": float(reco[0]), "steps_played": int(reco_steps[0])},
            "do_nothing": {"score": float(dn[0]), "steps_played": int(dn_steps[0])},
            "total_steps": int(total[0]),
            "ref_do_nothing_costs": num(s_dn.ravel(), 8),
            "ref_reconnect_costs": num(s_rp.ravel(), 8),
            "ref_reconnect_load_sums": num(lp.sum(axis=1)[1:], 9),
        }
        print(f"score: reconnect {reco[0]:.4f} ({reco_steps[0]} steps), do-nothing {dn[0]:.4f} ({dn_steps[0]} steps)")
        return out
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main():
    for name in EPISODE_ENVS:
        write_fixture(f"episodes_{name}.json.bz2", {"env": name, "provenance": provenance("episodes.py"), "runs": do_nothing_runs(name)})
        tr = traces(name)
        if name == "l2rpn_wcci_2020":
            tr.append(maintenance_trace())
        write_fixture(f"traces_{name}.json.bz2", {"env": name, "provenance": provenance("episodes.py"), "traces": tr})
    for name in ["l2rpn_case14_sandbox", "l2rpn_wcci_2020", "rte_case5_example"]:
        write_fixture(f"obs_json_{name}.json.bz2", {"env": name, "provenance": provenance("episodes.py"), "observations": obs_json(name)})
        write_fixture(f"simulate_{name}.json.bz2", {"env": name, "provenance": provenance("episodes.py"), **simulate_fixture(name)})
    write_fixture("score_l2rpn_wcci_2020.json.bz2", {"provenance": provenance("episodes.py"), **score_fixture()})


if __name__ == "__main__":
    main()
