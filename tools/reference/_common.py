"""Helpers shared by the reference-fixture scripts (real Grid2Op + LightSim2Grid)."""
import bz2
import json
import os
import pathlib
import sys
import warnings

warnings.filterwarnings("ignore")
os.environ.setdefault("PYTHONWARNINGS", "ignore")

import grid2op  # noqa: E402
import lightsim2grid  # noqa: E402
import numpy as np  # noqa: E402
from lightsim2grid import LightSimBackend  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
DATA = ROOT / "data"
FIXTURES = ROOT / "grid" / "tests" / "fixtures"
ENVS = ["rte_case5_example", "l2rpn_case14_sandbox", "l2rpn_wcci_2020", "l2rpn_neurips_2020_track1"]


WHEEL_DATA = pathlib.Path(grid2op.__file__).parent / "data"


def env_path(name):
    """The env folder bundled under data/, else the one the grid2op wheel ships (rte_case118_example)."""
    return DATA / name if (DATA / name).exists() else WHEEL_DATA / name


def make_env(name, **kwargs):
    """The env folder `env_path` finds, with LightSimBackend, as Grid2Op loads it."""
    return grid2op.make(str(env_path(name)), backend=LightSimBackend(), **kwargs)


def provenance(script):
    return {
        "script": f"tools/reference/{script}",
        "grid2op": grid2op.__version__,
        "lightsim2grid": lightsim2grid.__version__,
        "numpy": np.__version__,
    }


def num(x, digits=12):
    """JSON-friendly number list: finite floats rounded to `digits` significant digits, None for NaN."""
    arr = np.asarray(x, dtype=np.float64).ravel()
    out = []
    for v in arr:
        if not np.isfinite(v):
            out.append(None)
        else:
            out.append(float(f"{v:.{digits}g}"))
    return out


def ints(x):
    return [int(v) for v in np.asarray(x).ravel()]


def write_fixture(name, payload):
    FIXTURES.mkdir(parents=True, exist_ok=True)
    path = FIXTURES / name
    raw = json.dumps(payload, separators=(",", ":")).encode()
    with bz2.open(path, "wb", compresslevel=9) as f:
        f.write(raw)
    print(f"wrote {path.relative_to(ROOT)} ({path.stat().st_size / 1024:.0f} KiB, {len(raw) / 1024:.0f} KiB raw)", file=sys.stderr)


def reconnect_first(env, obs):
    """The reconnecting agent of the fixtures (the Rust `reconnect` baseline's rule): set back
    the first line that is out, out of cooldown and not in maintenance; else do nothing."""
    out = [ln for ln in range(env.n_line) if not obs.line_status[ln] and obs.time_before_cooldown_line[ln] == 0 and obs.time_next_maintenance[ln] != 0]
    return env.action_space({"set_line_status": [(int(out[0]), 1)]}) if out else env.action_space({})
