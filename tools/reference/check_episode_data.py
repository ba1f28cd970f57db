#!/usr/bin/env python3
"""Check an episode `grid-eval --episode-logs` wrote against real Grid2Op.

    python tools/reference/check_episode_data.py <env folder> <logs folder> <episode name> <trace.jsonl>

1. `grid2op.Episode.EpisodeData.from_disk(<logs folder>, <episode name>)` loads it, and
   `EpisodeData.list_episode` lists it; every `.npz` has the shape and dtype the Runner gives it;
2. its space descriptions and parameters are Grid2Op's own for that env (`cls_to_dict`,
   `parameters.to_dict()`);
3. its actions are those of the grid-eval trace (`--trace-dir`), step by step;
4. replayed in real Grid2Op (LightSimBackend, the episode's scenario, seed and length), the
   actions give the same number of steps, the same env modifications, and observations
   within 1e-5 (relative, 1e-5 absolute floor) of the stored ones, game over included, and the
   opponent's attacks the stored ones.

Prints one JSON line of what it compared; exit code 1 at the first difference.
"""
import json
import os
import sys
import warnings
from pathlib import Path

warnings.filterwarnings("ignore")

import grid2op  # noqa: E402
import numpy as np  # noqa: E402
from grid2op.Episode import EpisodeData  # noqa: E402
from lightsim2grid import LightSimBackend  # noqa: E402

RTOL = ATOL = 1e-5


def fail(msg):
    print(msg)
    sys.exit(1)


def same_values(a, b, rtol=1e-6):
    """Two cls_to_dict values: equal, numbers within float32 rounding."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_values(a[k], b[k], rtol) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same_values(x, y, rtol) for x, y in zip(a, b, strict=False))
    if isinstance(a, bool) or isinstance(b, bool):
        return a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return abs(a - b) <= rtol * max(abs(a), abs(b), 1.0)
    return a == b


def check_spaces(env, logs):
    spaces = {"dict_observation_space.json": env.observation_space, "dict_action_space.json": env.action_space,
              "dict_env_modification_space.json": env._helper_action_env, "dict_attack_space.json": env._opponent_action_space}
    for file, space in spaces.items():
        ours = json.loads(Path(logs, file).read_text())
        theirs = json.loads(json.dumps(space.cls_to_dict()))
        # Grid2Op's env_name carries its backend's class name ("...LightSimBackend")
        ours.pop("env_name"), theirs.pop("env_name")
        if ours.keys() != theirs.keys():
            fail(f"{file}: keys differ: ours only {sorted(ours.keys() - theirs.keys())}, Grid2Op's only {sorted(theirs.keys() - ours.keys())}")
        for k in theirs:
            if not same_values(ours[k], theirs[k]):
                fail(f"{file}: `{k}` is {ours[k]}, Grid2Op's {theirs[k]}")


def check_arrays(env, logs, name, length, n_steps):
    """Every .npz as the Runner writes it: shapes for the episode's whole length, dtypes, and
    what fills the rows after the last step played."""
    d = os.path.join(logs, name)
    data = lambda f: np.load(os.path.join(d, f + ".npz"))["data"]  # noqa: E731
    expected = {"actions": ((length, env.action_space.n), np.float32), "observations": ((length + 1, env.observation_space.n), np.float32),
                "env_modifications": ((length, env._helper_action_env.n), np.float32),
                "opponent_attack": ((length, env._opponent_action_space.n), np.float32), "rewards": ((length,), np.float32),
                "agent_exec_times": ((length,), np.float32), "disc_lines_cascading_failure": ((length, env.n_line), np.bool_)}
    for f, (shape, dtype) in expected.items():
        a = data(f)
        if a.shape != shape or a.dtype != dtype:
            fail(f"{f}.npz: shape {a.shape} {a.dtype}, Grid2Op's Runner writes {shape} {np.dtype(dtype)}")
    if not (np.isnan(data("actions")[n_steps:]).all() and np.isnan(data("observations")[n_steps + 1:]).all() and np.isnan(data("rewards")[n_steps:]).all()):
        fail("rows after the last step are not NaN")
    if not (np.isfinite(data("actions")[:n_steps]).all() and np.isfinite(data("rewards")[:n_steps]).all()):
        fail("a played step has a NaN action or reward")
    if not ((data("opponent_attack")[n_steps:] == 0).all() and data("disc_lines_cascading_failure")[n_steps:].all()):
        fail("rows after the last step: attacks not 0 or cascade lines not True")
    if name not in [episode for _, episode in EpisodeData.list_episode(logs)]:
        fail(f"EpisodeData.list_episode({logs}) does not list {name}")


def close(a, b):
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and bool(np.all(np.isclose(a, b, rtol=RTOL, atol=ATOL, equal_nan=True)))


def worst(a, b, names):
    d = np.abs(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)) / np.maximum(np.abs(b), 1.0)
    i = int(np.nanargmax(d))
    return f"entry {i} ({names[i]}): ours {a[i]}, Grid2Op {b[i]}"


def vect_names(obj):
    names = []
    for attr, n in zip(obj.attr_list_vect, obj.shapes(), strict=False):
        names += [f"{attr}[{j}]" for j in range(int(n))]
    return names


def main():
    env_dir, logs, name, trace_path = sys.argv[1:5]
    ep = EpisodeData.from_disk(logs, name)
    meta = ep.meta
    trace = [json.loads(line) for line in Path(trace_path).read_text().splitlines()]
    n_steps = int(meta["nb_timestep_played"])
    if len(ep.actions) != n_steps or len(ep.observations) != n_steps + 1 or len(trace) != n_steps:
        fail(f"{len(ep.actions)} actions and {len(ep.observations)} observations loaded, {n_steps} steps in the meta, {len(trace)} in the trace")

    env = grid2op.make(env_dir, backend=LightSimBackend())
    check_spaces(env, logs)
    check_arrays(env, logs, name, int(meta["chronics_max_timestep"]), n_steps)
    if len(ep.attacks) != int(meta["chronics_max_timestep"]):
        fail(f"{len(ep.attacks)} attacks loaded for an episode of {meta['chronics_max_timestep']} steps")
    ours_params = json.loads(Path(logs, name, "_parameters.json").read_text())
    if not same_values(ours_params, json.loads(json.dumps(env.parameters.to_dict()))):
        fail(f"_parameters.json: {ours_params} differs from Grid2Op's {env.parameters.to_dict()}")

    scenario = os.path.basename(meta["chronics_path"].rstrip("/"))
    names = [os.path.basename(str(p).rstrip("/")) for p in env.chronics_handler.subpaths]
    env.set_id(names.index(scenario))
    length = int(meta["chronics_max_timestep"])
    full = env.chronics_handler.real_data.max_timestep() if hasattr(env.chronics_handler.real_data, "max_timestep") else None
    obs = env.reset(seed=int(meta["env_seed"]), options=None if length == full else {"max step": length})
    names_obs = vect_names(obs)
    if not close(ep.observations[0].to_vect(), obs.to_vect()):
        fail(f"initial observation: {worst(ep.observations[0].to_vect(), obs.to_vect(), names_obs)}")
    done, acted, attacked, t = False, 0, 0, 0
    while not done:
        # the stored action's class is named after the env alone (Grid2Op's own adds its
        # backend's name): into this env's class through its vector
        act = env.action_space.from_vect(ep.actions[t].to_vect())
        if act != env.action_space(trace[t]["action"]):
            fail(f"step {t + 1}: the stored action differs from the trace's {trace[t]['action']}")
        acted += int(act != env.action_space({}))
        obs, reward, done, info = env.step(act)
        t += 1
        if t > n_steps:
            fail(f"Grid2Op plays on past the {n_steps} steps stored")
        if not close(ep.env_actions[t - 1].to_vect(), env._env_modification.to_vect()):
            fail(f"step {t}: env modification: {worst(ep.env_actions[t - 1].to_vect(), env._env_modification.to_vect(), vect_names(env._env_modification))}")
        # the opponent's attack, as the Runner stores it (its ongoing attack; zeros without one)
        attack = env._oppSpace.last_attack
        theirs = attack.to_vect() if attack is not None else np.zeros(env._opponent_action_space.n, dtype=np.float32)
        if not close(ep.attacks[t - 1].to_vect() if ep.attacks[t - 1] is not None else [], theirs):
            fail(f"step {t}: attack differs: ours {ep.attacks[t - 1].to_vect()}, Grid2Op's {theirs}")
        attacked += int(attack is not None)
        if not close(ep.observations[t].to_vect(), obs.to_vect()):
            fail(f"step {t}: observation: {worst(ep.observations[t].to_vect(), obs.to_vect(), names_obs)}")
    if t != n_steps:
        fail(f"Grid2Op's episode ended after {t} steps, {n_steps} stored")
    print(json.dumps({"episode": name, "steps": n_steps, "actions": acted, "game_over": bool(info.get("exception")), "attacked_steps": attacked, "observations_compared": n_steps + 1}))


if __name__ == "__main__":
    main()
