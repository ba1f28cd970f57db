#!/usr/bin/env python3
"""Reference runs from real Grid2Op 1.12.6 + LightSim2Grid on the generated scenario sets
(data/<env>_generated, made by tools/scenarios/generate.py).

    .venv/bin/python tools/reference/generated.py survey   l2rpn_wcci_2020_generated
    .venv/bin/python tools/reference/generated.py fixtures l2rpn_wcci_2020_generated NAME [NAME ...] --traces

survey: do-nothing with seed 0 (`env.set_id(i); env.reset(seed=0)`) on every scenario of the
set: steps played and the reason of the game over, and the steps played by do-nothing on the
same scenario without maintenance; written to tools/scenarios/survey_<env>.json (data/README.md's
table is made from it).

fixtures: for the named scenarios, do-nothing and Grid2Op's `RecoPowerlineAgent` with seed 0,
steps played and rho every RHO_EVERY steps, in grid/tests/fixtures/episodes_<env>.json.bz2; the
maintenance Grid2Op drew for seed 0 frozen into maintenance_<env>_<scenario>_seed0.csv.bz2 so
that the Rust test replays the same schedule; with --traces, the scripted action traces of
episodes.py on the first of them where one of the two runs to the script's end
(traces_<env>.json.bz2; on the generated case14 scenarios the script ends the game early).
"""
import argparse
import json

from _common import ROOT, make_env, num, provenance, write_fixture
from episodes import export_maintenance, scenario_name, traces
from grid2op.Agent import DoNothingAgent, RecoPowerlineAgent
from grid2op.Chronics import GridStateFromFileWithForecasts

RHO_EVERY = 50


def scenario_ids(env):
    """The env's scenario folder names, in Grid2Op's `set_id` order."""
    return [str(p).rstrip("/").split("/")[-1] for p in env.chronics_handler.subpaths]


def set_scenario(env, name):
    ids = scenario_ids(env)
    if name not in ids:
        raise SystemExit(f"error: no scenario {name} in {env.chronics_handler.path}")
    env.set_id(ids.index(name))


def play(env, agent, name):
    set_scenario(env, name)
    obs = env.reset(seed=0)
    rho = [num(obs.rho, 7)]
    steps, reason, reward, done = 0, None, 0.0, False
    while not done:
        obs, reward, done, info = env.step(agent.act(obs, reward, done))
        steps += 1
        if done and info["exception"]:
            reason = str(info["exception"][0])[:200]
        elif steps % RHO_EVERY == 0:
            rho.append(num(obs.rho, 7))
    return {"steps_played": steps, "max_steps": int(env.max_episode_duration()), "game_over": reason, "rho": rho}


def survey(env_name):
    env = make_env(env_name)
    # the same scenarios without any maintenance: what the maintenance costs do-nothing
    bare = make_env(env_name, data_feeding_kwargs={"gridvalueClass": GridStateFromFileWithForecasts})
    rows = []
    for name in scenario_ids(env):
        r = play(env, DoNothingAgent(env.action_space), name)
        b = play(bare, DoNothingAgent(bare.action_space), name)
        rows.append({"scenario": name, "seed": 0, "steps_played": r["steps_played"], "max_steps": r["max_steps"], "game_over": r["game_over"],
                     "steps_played_without_maintenance": b["steps_played"]})
        print(f"{name}: {r['steps_played']} / {r['max_steps']} ({b['steps_played']} without maintenance)", flush=True)
    out = ROOT / "tools" / "scenarios" / f"survey_{env_name}.json"
    out.write_text(json.dumps({"env": env_name, "agent": "do-nothing", "provenance": provenance("generated.py"), "runs": rows}, indent=1) + "\n")
    done = sum(r["steps_played"] == r["max_steps"] for r in rows)
    print(f"do-nothing finishes {done} of {len(rows)} scenarios; wrote {out.relative_to(ROOT)}")


def fixtures(env_name, names, with_traces):
    env = make_env(env_name)
    runs = []
    for name in names:
        set_scenario(env, name)
        env.reset(seed=0)
        maint = export_maintenance(env, env_name, scenario_name(env))
        for label, agent in (("do-nothing", DoNothingAgent(env.action_space)), ("reconnect", RecoPowerlineAgent(env.action_space))):
            r = play(env, agent, name)
            runs.append({"scenario": name, "seed": 0, "agent": label, "maintenance_file": maint, **r})
            print(f"{name} {label}: {r['steps_played']} / {r['max_steps']} ({r['game_over']})", flush=True)
    write_fixture(f"episodes_{env_name}.json.bz2", {"env": env_name, "provenance": provenance("generated.py"), "rho_every": RHO_EVERY, "runs": runs})
    if not with_traces:
        return
    # the scripted traces of episodes.py, on the first named scenario where one of them runs to
    # the script's end (step 30 isolates a load on purpose); with the default rules, step 3
    # (a split and a line out at once) ends the game on these scenarios
    ids = scenario_ids(env)
    for name in names:
        tr = traces(env_name, chronic=ids.index(name))
        if any(len(t["steps"]) >= 30 for t in tr):
            break
    else:
        raise SystemExit("error: the scripted traces end the game early on every named scenario")
    write_fixture(f"traces_{env_name}.json.bz2", {"env": env_name, "provenance": provenance("generated.py"), "traces": tr})


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("command", choices=["survey", "fixtures"])
    ap.add_argument("env")
    ap.add_argument("scenarios", nargs="*", help="fixtures: the scenarios to play")
    ap.add_argument("--traces", action="store_true", help="fixtures: also the scripted action traces")
    a = ap.parse_args()
    if a.command == "survey":
        survey(a.env)
    else:
        fixtures(a.env, a.scenarios, a.traces)


if __name__ == "__main__":
    main()
