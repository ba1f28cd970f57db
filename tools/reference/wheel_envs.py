#!/usr/bin/env python3
"""Every env folder of the installed grid2op wheel: does it play here, and does do-nothing match
Grid2Op? For each env (each mix of a multi-mix folder) the first scenario is played to its end
with do-nothing and seed 0, in real Grid2Op 1.12.6 + LightSim2Grid and with `grid-eval`, and a
markdown table is printed (the README's). Grid2Op's side is also written as the fixture
grid/tests/fixtures/wheel_envs.json.bz2 (each folder, its first scenario and Grid2Op's do-nothing
steps), which grid/tests/wheel_envs.rs plays again on the wheel's folders.

    .venv/bin/python tools/reference/wheel_envs.py [--grid-eval target/debug/grid-eval]
"""
import argparse
import json
import os
import pathlib
import subprocess
import tempfile
import warnings

warnings.filterwarnings("ignore")

import grid2op  # noqa: E402
from _common import ROOT, provenance, write_fixture  # noqa: E402
from lightsim2grid import LightSimBackend  # noqa: E402


def grid2op_run(path):
    try:
        env = grid2op.make(str(path), backend=LightSimBackend())
    except Exception as e:  # noqa: BLE001 - reported in the table
        return None, None, f"does not load: {type(e).__name__}", None
    env.set_id(0)
    obs = env.reset(seed=0)
    scenario = os.path.basename(str(env.chronics_handler.get_id()))
    cls = type(env)
    storage = None
    if cls.n_storage > 0:
        # storage units at rest: where they sit, and their charge and bus angle over the first steps
        storage = {"names": list(map(str, cls.name_storage)), "pos_topo_vect": [int(p) for p in cls.storage_pos_topo_vect],
                   "charge": [[float(x) for x in obs.storage_charge]], "theta": [[float(x) for x in obs.storage_theta]]}
    steps, done = 0, False
    while not done:
        obs, _r, done, _info = env.step(env.action_space({}))
        steps += 1
        if storage is not None and steps <= 10 and not done:
            storage["charge"].append([float(x) for x in obs.storage_charge])
            storage["theta"].append([float(x) for x in obs.storage_theta])
    return scenario, steps, None, storage


def ours(grid_eval, path, scenario):
    with tempfile.TemporaryDirectory() as d:
        report = pathlib.Path(d) / "r.json"
        args = [grid_eval, "--env", str(path), "--agent", "do-nothing", "--seed", "0", "--quiet", "--report", str(report)]
        if scenario:
            args += ["--scenarios", scenario]
        else:
            args += ["--episodes", "1"]
        p = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=1800)
        if p.returncode != 0:
            last = (p.stderr.strip().splitlines() or ["?"])[-1]
            return None, last.replace(str(path), "…")[:160]
        ep = json.loads(report.read_text())["episodes"][0]
        return ep["steps_played"], None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid-eval", default=str(ROOT / "target/debug/grid-eval"))
    args = ap.parse_args()
    data = pathlib.Path(grid2op.__file__).parent / "data"
    rows, reference = [], []
    for env_dir in sorted(p for p in data.iterdir() if p.is_dir() and not p.name.startswith("_")):
        mixes = [env_dir] if (env_dir / "grid.json").exists() or not any((m / "grid.json").exists() for m in env_dir.iterdir() if m.is_dir()) \
            else sorted(m for m in env_dir.iterdir() if (m / "grid.json").exists())
        for path in mixes:
            label = path.relative_to(data).as_posix()
            scenario, g_steps, g_err, storage = grid2op_run(path)
            o_steps, o_err = ours(args.grid_eval, path, scenario)
            if o_err:
                plays, here, match = "no", o_err, "—"
            else:
                plays, here = "yes", str(o_steps)
                match = "—" if g_steps is None else ("yes" if o_steps == g_steps else "no")
            reference.append({"env": label, "scenario": scenario, "grid2op_steps": g_steps, "grid2op_error": g_err, "storage": storage})
            rows.append((label, scenario or "", plays, here, str(g_steps) if g_steps is not None else g_err, match))
            print(rows[-1], flush=True)
    write_fixture("wheel_envs.json.bz2", {"provenance": provenance("wheel_envs.py"), "envs": reference})
    print()
    print("| env folder (grid2op 1.12.6 wheel) | scenario | plays here | do-nothing steps here | in Grid2Op | same |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print("| `" + r[0] + "` | " + " | ".join(r[1:]) + " |")


if __name__ == "__main__":
    main()
