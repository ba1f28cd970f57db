#!/usr/bin/env python3
"""Side-by-side timing of one AC power flow: ours (grid crate, release build) and
LightSim2Grid's `LightSimBackend.runpf()` on the same states, in the same run.

For every bundled env and the wheel's 118-bus rte_case118_example: the state of the first chronic's first step (seed 0), and that state
with one substation split (the first substation of 4+ elements whose split converges: its
second half on bus 2). "same topology" repeats the solve on the unchanged state;
"after topology change" alternates between the two topologies before each solve. Ours starts
from the DC angles every time, as LightSimBackend does (no warm start). The two alternate in rounds.

    .venv/bin/python tools/bench/powerflow_vs_lightsim.py [--repeats 1000] [--rounds 5]
"""
import argparse
import json
import pathlib
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "reference"))
import numpy as np  # noqa: E402
from _common import ENVS, ROOT, env_path, make_env  # noqa: E402


def ls_state(env, name):
    env.set_id(0)
    env.reset(seed=0)
    g = env.backend._grid
    return {
        "env_dir": str(env_path(name)),
        "load_p": [float(x.target_p_mw) for x in g.get_loads()],
        "load_q": [float(x.target_q_mvar) for x in g.get_loads()],
        "gen_p": [float(x.target_p_mw) for x in g.get_generators()],
        "gen_v_pu": [float(x.target_vm_pu) for x in g.get_generators()],
        "topo_base": [int(x) for x in env.backend.get_topo_vect()],
    }


def split_action(env):
    cls = type(env)
    for sub in range(cls.n_sub):
        n = int(cls.sub_info[sub])
        if n < 4:
            continue
        buses = np.ones(n, dtype=int)
        buses[n // 2:] = 2
        act = env.action_space({"set_bus": {"substations_id": [(sub, buses)]}})
        bk = env.backend.copy()
        ba = env._backend_action_class()
        ba += act
        bk.apply_action(ba)
        conv = bk.runpf()
        conv = conv[0] if isinstance(conv, tuple) else conv
        if conv:
            return act, [int(x) for x in bk.get_topo_vect()]
    raise RuntimeError("no converging split")


def time_lightsim(env, act_split, repeats):
    base_bk = env.backend.copy()
    same = []
    for _ in range(repeats):
        t = time.perf_counter()
        base_bk.runpf()
        same.append((time.perf_counter() - t) * 1e6)
    # alternate topologies: apply (untimed), then solve (timed)
    bk = env.backend.copy()
    act_base = env.action_space({"set_bus": {"substations_id": [(s, np.ones(type(env).sub_info[s], dtype=int))
                                                               for s in range(type(env).n_sub)]}})
    change = []
    for i in range(repeats):
        ba = env._backend_action_class()
        ba += act_split if i % 2 == 0 else act_base
        bk.apply_action(ba)
        t = time.perf_counter()
        bk.runpf()
        change.append((time.perf_counter() - t) * 1e6)
    return float(np.median(same)), float(np.median(change))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "grid", "--example", "pf_timing"], cwd=ROOT, check=True)
    exe = ROOT / "target" / "release" / "examples" / "pf_timing"
    rows = []
    for name in ENVS + ["rte_case118_example"]:  # the last from the grid2op wheel: 118 buses
        env = make_env(name)
        state = ls_state(env, name)
        act_split, topo_split = split_action(env)
        state["topo_split"] = topo_split
        with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
            json.dump(state, f)
        # ours, then LightSim2Grid, in turn: both meet the same periods of this shared machine
        rounds = []
        for _ in range(args.rounds):
            ours = json.loads(subprocess.run([str(exe), f.name, str(args.repeats)], capture_output=True, text=True, check=True).stdout)
            ls_same, ls_change = time_lightsim(env, act_split, args.repeats)
            rounds.append((ours["same_topology_us"], ls_same, ours["after_topology_change_us"], ls_change,
                           ours["cached_topology_switch_us"]))
        rows.append((name, *(float(np.median(col)) for col in zip(*rounds, strict=True)),
                     [r[0] / r[1] for r in rounds]))
    print(f"{'env':<28} {'same topology: ours':>20} {'LightSim':>10} {'ratio':>7}   {'after change: ours':>19} {'LightSim':>10} {'ratio':>7}"
          f"   {'cached switch: ours':>19} {'ratio':>7}   {'same, rounds':>12}")
    for name, o1, l1, o2, l2, o3, same in rows:
        print(f"{name:<28} {o1:>17.1f} µs {l1:>7.1f} µs {o1 / l1:>7.2f}   {o2:>16.1f} µs {l2:>7.1f} µs {o2 / l2:>7.2f}"
              f"   {o3:>16.1f} µs {o3 / l2:>7.2f}   {min(same):.2f}-{max(same):.2f}")
    print("ratio = ours / LightSim2Grid (medians over the rounds of each one's median); below 1.0 means ours is faster;")
    print("same, rounds: the lowest and highest same-topology ratio of one round.")
    print("after change: every solve follows a topology change (ours rebuilds the structure and its ordering);")
    print("cached switch: the same alternation with our structure cache on (LightSim2Grid has no such cache).")


if __name__ == "__main__":
    main()
