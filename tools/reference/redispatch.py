#!/usr/bin/env python3
"""Scripted redispatching traces from real Grid2Op 1.12.6 + LightSim2Grid, for the Rust env tests.

Writes grid/tests/fixtures/redispatch.json.bz2: on l2rpn_case14_sandbox and l2rpn_wcci_2020
(chronic 0, seed 0, the maintenance Grid2Op draws exported as in episodes.py), a script of
redispatch actions — within the ramps, accumulated past them (the dispatch catches up over
several steps), on two generators at once, with a topology change, back to 0, on a wind
generator and above a ramp (ambiguous), one that would put a target above pmax - pmin
(refused; once with a line disconnection, which Grid2Op still plays but counts no cooldown
for) — and per step the info flags, target / actual dispatch, gen_p, rho, topology, line
status, cooldowns and the step's cost (`L2RPNSandBoxScore`); at some steps also
`obs.simulate` of a redispatch from that observation.

    .venv/bin/python tools/reference/redispatch.py
"""
import numpy as np
from _common import make_env, num, provenance, write_fixture
from episodes import export_maintenance, scenario_name
from episodes import record as episodes_record
from grid2op.Reward import L2RPNSandBoxScore

ENVS = ["l2rpn_case14_sandbox", "l2rpn_wcci_2020"]
STEPS = 40


def pick_gens(env, obs):
    """Two redispatchable generators producing at reset, largest ramps first, and the one
    whose pmax - pmin is fewest ramps away (for the refused target)."""
    cls = type(env)
    ok = [g for g in range(cls.n_gen) if cls.gen_redispatchable[g] and cls.gen_max_ramp_up[g] > 0 and obs.gen_p[g] > cls.gen_pmin[g] + cls.gen_max_ramp_down[g]]
    ok.sort(key=lambda g: -cls.gen_max_ramp_up[g])
    small = min((g for g in range(cls.n_gen) if cls.gen_redispatchable[g] and cls.gen_max_ramp_up[g] > 0),
                key=lambda g: (cls.gen_pmax[g] - cls.gen_pmin[g]) / cls.gen_max_ramp_up[g])
    wind = next(g for g in range(cls.n_gen) if not cls.gen_redispatchable[g])
    return ok[0], ok[1], small, wind


def record(obs, info, done, step, act_dict):
    """episodes.py's step record (flags, topology, line status, cooldowns, rho) with the
    redispatching: the flag, target / actual dispatch, gen_p and the step's cost."""
    r = episodes_record(obs, info, done, step, act_dict)
    r["failed_redispatching"] = bool(info.get("failed_redispatching", False))
    if not done:
        r.update({
            "target_dispatch": num(obs.target_dispatch, 9),
            "actual_dispatch": num(obs.actual_dispatch, 9),
            "gen_p": num(obs.gen_p, 9),
            # the step's L2RPN 2020 operational cost (losses and redispatched energy)
            "cost": float(info["rewards"]["cost"]),
        })
    return r


def trace(name):
    env = make_env(name, other_rewards={"cost": L2RPNSandBoxScore})
    cls = type(env)
    env.set_id(0)
    obs = env.reset(seed=0)
    a, b, small, wind = pick_gens(env, obs)
    ra, rb = float(cls.gen_max_ramp_up[a]), float(cls.gen_max_ramp_down[b])
    na, nb, ns, nw = (str(cls.name_gen[g]) for g in (a, b, small, wind))
    sub = next(s for s in range(cls.n_sub) if cls.sub_info[s] >= 4)
    # a line whose disconnection the grid survives
    line = next(int(ln) for ln in np.argsort(obs.rho) if not obs.simulate(env.action_space({"set_line_status": [(int(ln), -1)]}))[2])
    refused_at = 34
    # enough +ramp steps on `small` to pass pmax - pmin at `refused_at`
    k = int(np.ceil((cls.gen_pmax[small] - cls.gen_pmin[small]) / cls.gen_max_ramp_up[small]))
    script = {
        1: {"redispatch": [(na, 0.5 * ra)]},
        3: {"redispatch": [(nb, -0.5 * rb)]},
        5: {"redispatch": [(na, ra)]},                                              # the target passes the ramp
        6: {"redispatch": [(na, ra)]},
        9: {"redispatch": [(na, -0.3 * ra), (nb, 0.25 * rb)]},                      # two at once
        11: {"redispatch": [(nw, 1.0)]},                                            # wind: ambiguous
        12: {"redispatch": [(na, ra * 1.5)]},                                       # above the ramp: ambiguous
        14: {"redispatch": [(nb, 0.25 * rb)], "set_bus": {"substations_id": [(sub, [1] * int(cls.sub_info[sub]))]}},
        18: {"redispatch": [(na, -1.2 * ra)]},
        19: {"redispatch": [(na, -ra)]},
        22: {"redispatch": [(nb, 0.25 * rb)]},                                      # b's target back to 0
    }
    if k <= refused_at - 25:
        for j in range(k + 1):
            script[refused_at - k + j] = {"redispatch": [(ns, float(cls.gen_max_ramp_up[small]))]}
        # a refused redispatch with a line disconnection: Grid2Op has put the topology in its
        # backend action already, so the line goes out, but the rules count a do-nothing (no
        # cooldown): it can come back at once
        script[refused_at]["set_line_status"] = [(line, -1)]
        script[refused_at + 1] = {"set_line_status": [(line, 1)]}
    out = {"env": name, "chronic": scenario_name(env), "seed": 0, "gens": {"a": a, "b": b, "small": small, "wind": wind},
           "maintenance_file": export_maintenance(env, name, scenario_name(env)), "steps": [], "simulate": []}
    for t in range(1, STEPS + 1):
        d = script.get(t, {})
        if t in (2, 7, 16):
            sim_d = {"redispatch": [(nb, -0.5 * rb)]}
            sim_obs, _, sim_done, sim_info = obs.simulate(env.action_space(sim_d))
            out["simulate"].append({"after_step": t - 1, "action": sim_d, "done": bool(sim_done),
                                    "failed_redispatching": bool(sim_info.get("failed_redispatching", False)),
                                    "actual_dispatch": num(sim_obs.actual_dispatch, 9), "target_dispatch": num(sim_obs.target_dispatch, 9),
                                    "rho": num(sim_obs.rho, 7)})
        obs, _, done, info = env.step(env.action_space(d))
        out["steps"].append(record(obs, info, done, t, {k2: [list(p) for p in v] if k2 == "redispatch" else v for k2, v in d.items()}))
        if done:
            break
    flags = [(s["step"], "A" if s["is_ambiguous"] else "F" if s["failed_redispatching"] else "I") for s in out["steps"]
             if s["is_ambiguous"] or s["failed_redispatching"] or s["is_illegal"]]
    print(f"{name}: gens {out['gens']}, {len(out['steps'])} steps, flagged {flags}")
    return out


def main():
    write_fixture("redispatch.json.bz2", {"provenance": provenance("redispatch.py"), "traces": [trace(n) for n in ENVS]})


if __name__ == "__main__":
    main()
