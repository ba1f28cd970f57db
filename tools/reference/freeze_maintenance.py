#!/usr/bin/env python3
"""The maintenance schedules real Grid2Op 1.12.6 draws for the episodes of a split, frozen into
files that `grid-eval --maintenance-dir DIR` replays. Our seeds draw the same schedules
(grid::numpy_random, checked by grid/tests/seeds.rs), so this is a cross-check, or a way to
replay a schedule with another simulator's episode.

    .venv/bin/python tools/reference/freeze_maintenance.py l2rpn_wcci_2020_generated --split test --out target/maintenance

Writes DIR/maintenance_<env>_<scenario>_seed<seed>.csv.bz2 (header: line names; one row per
step, 1 = in maintenance) for each split entry whose scenario draws its maintenance at random.
"""
import argparse
import bz2
import json
import os
import pathlib
import warnings

warnings.filterwarnings("ignore")

import numpy as np  # noqa: E402
from _common import ROOT, make_env  # noqa: E402
from generated import scenario_ids  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("env", help="env folder name under data/")
    ap.add_argument("--split", default="test")
    ap.add_argument("--splits-file", default=str(ROOT / "train/splits.json"))
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    entries = json.loads(pathlib.Path(args.splits_file).read_text())[args.env][args.split]
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = make_env(args.env)
    ids = scenario_ids(env)
    for e in entries:
        env.set_id(ids.index(e["scenario"]))
        # the split's episodes are whole scenarios: no "max step" option (it changes the draw)
        env.reset(seed=int(e["seed"]))
        if not os.path.exists(os.path.join(str(env.chronics_handler.get_id()), "maintenance_meta.json")):
            continue
        arr = np.asarray(env.chronics_handler.real_data.data.maintenance).astype(int)
        path = out / f"maintenance_{args.env}_{e['scenario']}_seed{e['seed']}.csv.bz2"
        with bz2.open(path, "wt") as f:
            f.write(";".join(type(env).name_line) + "\n")
            for row in arr:
                f.write(";".join(str(int(v)) for v in row) + "\n")
        print(f"{path}: {int(arr.sum())} line-steps in maintenance", flush=True)


if __name__ == "__main__":
    main()
