#!/usr/bin/env python3
"""Load observations written by our simulator (Grid2Op JSON) with Grid2Op's own
`obs.from_json`, and check the values read back.

    python tools/reference/check_obs_json.py <env folder> <file.json>

The file holds {"observations": [<obs.to_json()-style dict>, ...]}. Prints one line per
observation; exit code 1 on the first that Grid2Op refuses or reads differently.
"""
import json
import sys
import warnings
from pathlib import Path

warnings.filterwarnings("ignore")

import grid2op  # noqa: E402
import numpy as np  # noqa: E402
from lightsim2grid import LightSimBackend  # noqa: E402


def main():
    env_dir, path = sys.argv[1], sys.argv[2]
    env = grid2op.make(env_dir, backend=LightSimBackend())
    obs = env.reset(seed=0)
    docs = json.loads(Path(path).read_text())["observations"]
    for i, d in enumerate(docs):
        o = obs.copy()
        try:
            o.from_json(d)
        except Exception as e:  # noqa: BLE001
            print(f"observation {i}: Grid2Op refused it: {e}")
            return 1
        for key in ["rho", "topo_vect", "line_status", "gen_p", "load_p", "p_or", "time_before_cooldown_sub", "time_next_maintenance",
                    "storage_charge", "storage_theta"]:
            if not np.allclose(np.asarray(getattr(o, key), dtype=float), np.asarray(d[key], dtype=float), atol=1e-4):
                print(f"observation {i}: {key} read back differently")
                return 1
        # and Grid2Op can use it: its own JSON of it has the same keys
        if sorted(o.to_json().keys()) != sorted(d.keys()):
            print(f"observation {i}: key set differs from Grid2Op's")
            return 1
        print(f"observation {i}: loaded by grid2op {grid2op.__version__} (max rho {float(np.max(o.rho)):.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
