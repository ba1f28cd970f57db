"""Generated scenarios for l2rpn_wcci_2020 (and l2rpn_case14_sandbox) with chronix2grid 1.2.0.post1.

    python tools/scenarios/generate.py scan   l2rpn_wcci_2020            # candidate start dates: load level
    python tools/scenarios/generate.py select l2rpn_wcci_2020            # write the plan from the scan
    python tools/scenarios/generate.py make   l2rpn_wcci_2020 [--only NAME ...] [--jobs 2]
    python tools/scenarios/generate.py splits l2rpn_wcci_2020            # train/splits.json entry
    python tools/scenarios/generate.py table  l2rpn_wcci_2020            # data/README.md's table

    python tools/scenarios/generate.py select l2rpn_wcci_2020_year       # the whole-year set: slots, calibration
    python tools/scenarios/generate.py make   l2rpn_wcci_2020_year --jobs 2
    python tools/scenarios/generate.py calibration l2rpn_wcci_2020_year  # data/README.md's calibration table

Run it with the interpreter of `tools/scenarios/setup.sh` (chronix2grid, pypsa 0.23, Grid2Op,
LightSim2Grid; `coinor-cbc` for the dispatch). Every scenario of the set is one entry of
`tools/scenarios/plan.json` (start date, seed, name): `make --only NAME` rebuilds it from the
same seeds, byte for byte.

case14: an input case built from the sandbox env folder (`build_case14`).

WCCI (region 2 of the 118-bus grid): chronix2grid generates loads, renewables and the dispatch of
the full grid (`case118_l2rpn_neurips_1x`, the one input case its wheel ships); a do-nothing AC
power flow of the full grid over the scenario gives the flows of the 8 boundary lines, which
become the 8 interconnection loads of the region, the way chronix2grid's
`getting_started/scripts/Create_chronics_subnet.py` cuts a region (its `match_names[2]` says which
end of which line feeds which load). The other loads and the generators map through the
`old_name` column of the WCCI `grid.json`; columns are written in the env's order.

Two kinds of set. *Filtered* (l2rpn_wcci_2020, l2rpn_case14_sandbox): start dates whose native load
lies in a band around the original's. *Calibrated* (l2rpn_wcci_2020_year, the entry has a
`calibration`): every month of the year, in week slots, each scenario's loads and renewables scaled
by its month's factor (the original's regional mean over chronix2grid's mean for that month, from
the scan of another entry), so every month has the original's load envelope; roles by slot, so
that no validation or test scenario overlaps a training one in time.
"""

from __future__ import annotations

import argparse
import bz2
import datetime as dt
import json
import os
import shutil
import subprocess
import sys
import tempfile
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
PLAN = Path(__file__).resolve().parent / "plan.json"

# Create_chronics_subnet.py, region 2: (load of the region, boundary line of the full grid)
FROM_OR = [("load_32_30", "64_67_183"), ("load_35_34", "68_76_12"), ("load_35_33", "68_74_9"), ("load_35_35", "68_69_171")]
FROM_EX = [("load_0_1", "14_32_108"), ("load_1_2", "18_33_109"), ("load_5_6", "29_37_117"), ("load_35_36", "67_68_184")]
DECIMALS = 2  # Create_chronics_subnet.py rounds the boundary flows to 2 decimals


def c2g_case_dir(case: str) -> Path:
    import chronix2grid

    return Path(chronix2grid.__file__).parent / "getting_started" / "example" / "input" / "generation" / case


def build_case14(env: dict, dest: Path) -> Path:
    """A chronix2grid input case for the case14 sandbox (the wheel has none): the sandbox's
    grid.json, its generators (marginal costs from the plan), its loads sized by their peak in the sandbox
    chronics times the plan's `load_scale` (chronix2grid's January is ~20 % above the sandbox's
    January for the same peak), placed at their substation's `grid_layout.json` position shifted positive, and
    chronix2grid's parameter files of case118 (same time step, noise and correlation lengths)."""
    base = ROOT / env["base"]
    case = dest / env["case"]
    case.mkdir(parents=True)
    shutil.copy(base / "grid.json", case / "grid.json")
    src = c2g_case_dir("case118_l2rpn_neurips_1x")
    for f in ("params.json", "params_load.json", "params_res.json", "params_opf.json", "params_loss.json"):
        shutil.copy(src / f, case / f)
    layout = json.loads((base / "grid_layout.json").read_text())
    xs = [v[0] for v in layout.values()]
    ys = [v[1] for v in layout.values()]
    shift = (1 - min(xs), 1 - min(ys))
    pos = {int(k.split("_")[1]): (v[0] + shift[0], v[1] + shift[1]) for k, v in layout.items()}
    (case / "grid_layout.json").write_text(json.dumps({k: [v[0] + shift[0], v[1] + shift[1]] for k, v in layout.items()}, indent=1))
    peaks = pd.concat([read_csv(d / "load_p.csv.bz2") for d in sorted((base / "chronics").iterdir())]).max()
    import pandapower as pp

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        net = pp.from_json(str(base / "grid.json"))
    rows = []
    for name, peak in peaks.items():
        bus = int(name.split("_")[1])
        x, y = pos[bus]
        rows.append({"name": name, "bus": bus, "Pmax": round(float(peak) * env["load_scale"], 1), "zone": "R1", "PF": 0.0, "type": "residential",
                     "x": round(x), "y": round(y), "vn_kv": float(net.bus.vn_kv[bus])})
    pd.DataFrame(rows).to_csv(case / "loads_charac.csv", index=False)
    prods = pd.read_csv(base / "prods_charac.csv")
    prods["marginal_cost"] = [env["marginal_cost"][n] for n in prods["name"]]
    prods["zone"] = "R1"
    prods["generator"] = range(len(prods))
    prods["x"] = [round(pos[int(b)][0]) for b in prods["bus"]]
    prods["y"] = [round(pos[int(b)][1]) for b in prods["bus"]]
    cols = ["name", "Pmax", "Pmin", "type", "bus", "max_ramp_up", "max_ramp_down", "min_up_time", "min_down_time", "marginal_cost",
            "shut_down_cost", "start_cost", "zone", "generator", "x", "y", "V"]
    prods[cols].to_csv(case / "prods_charac.csv", index=False)
    n_line = len(net.line) + len(net.trafo)
    (case / "config.py").write_text((src / "config.py").read_text().replace("[99999] * 186", f"[99999] * {n_line}"))
    return case


def input_case(env: dict, tmp: Path, scale: float = 1.0) -> Path:
    """The chronix2grid input case of a plan entry: the wheel's, or one built from the env;
    with `scale` != 1 a copy whose loads and wind and solar units have their Pmax scaled
    (chronix2grid draws both in proportion to Pmax; the dispatch then balances the rest)."""
    if env["case"] == "case14_sandbox":
        return build_case14(env, tmp)
    src = c2g_case_dir(env["case"])
    if scale == 1.0:
        return src
    case = tmp / src.name
    shutil.copytree(src, case, ignore=shutil.ignore_patterns("__pycache__"))
    loads = pd.read_csv(case / "loads_charac.csv")
    loads["Pmax"] = (loads["Pmax"] * scale).round(3)
    loads.to_csv(case / "loads_charac.csv", index=False)
    prods = pd.read_csv(case / "prods_charac.csv")
    res = prods["type"].isin(["wind", "solar"])
    prods.loc[res, "Pmax"] = (prods.loc[res, "Pmax"] * scale).round(3)
    prods.to_csv(case / "prods_charac.csv", index=False)
    return case


def load_plan() -> dict:
    return json.loads(PLAN.read_text())


def update_plan(env_name: str, **fields) -> None:
    """Write these fields of one entry, re-reading the file first (another entry may have
    changed since this command started)."""
    plan = load_plan()
    plan[env_name].update(fields)
    PLAN.write_text(json.dumps(plan, indent=1) + "\n")


# chronix2grid 1.2.0.post1 calls `Dispatcher.save_results(params, folder)` without its prng, which
# then draws the noise of prod_p_forecasted from an unseeded `default_rng()`: the same seeds gave
# another prod_p_forecasted on every run. The dispatch seed seeds that draw too.
SEEDED_CHRONIX2GRID = """
import numpy.random
import chronix2grid.generation.dispatch.EconomicDispatch as ed
ed.default_rng = lambda seed=None: numpy.random.default_rng({seed} if seed is None else seed)
from chronix2grid.main import generate_mp
generate_mp()
"""


def run_chronix2grid(case_dir: Path, start_date: str, weeks: int, seed: int, mode: str, out: Path) -> Path:
    """One chronix2grid scenario in `out`; returns the folder of its raw output.

    chronix2grid writes temporary files inside its input folder: each run gets its own copy of
    the case (the 28 MB of shared patterns are linked), so that runs can go in parallel."""
    gen = out / "input" / "generation"
    gen.mkdir(parents=True)
    shutil.copytree(case_dir, gen / case_dir.name, ignore=shutil.ignore_patterns("__pycache__"))
    os.symlink(c2g_case_dir("patterns"), gen / "patterns")
    cmd = [
        sys.executable, "-c", SEEDED_CHRONIX2GRID.format(seed=seed),
        "--case", case_dir.name, "--input-folder", str(out / "input"),
        "--start-date", start_date, "--weeks", str(weeks), "--by-n-weeks", str(weeks), "--n_scenarios", "1",
        "--mode", mode, "--output-folder", str(out / "output"),
        "--seed-for-loads", str(seed), "--seed-for-res", str(seed), "--seed-for-dispatch", str(seed),
        "--ignore-warnings", "--nb_core", "1",
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=out)
    raw = out / "output" / "generation" / case_dir.name / start_date / "Scenario_0"
    if r.returncode != 0 or not (raw / "load_p.csv.bz2").exists():
        raise RuntimeError(f"chronix2grid failed for {start_date} seed {seed} (mode {mode}):\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}")
    return raw


def read_csv(path: Path) -> pd.DataFrame:
    return pd.read_csv(path, sep=";")


def element_names(env: dict) -> dict:
    """The env's loads and generators, in the env's order, with their names in the grid that
    chronix2grid generates for: the full 118-bus grid's names (the `old_name` column of the
    WCCI `grid.json`), or the same names (case14, generated as it is)."""
    base = ROOT / env["base"]
    if "region" not in env:
        ref = base / "chronics" / env["reference_scenario"]
        loads = list(read_csv(ref / "load_p.csv.bz2").columns)
        gens = list(read_csv(ref / "prod_p.csv.bz2").columns)
        return {"load_names": loads, "native_loads": [(n, n) for n in loads], "gens": [(n, n) for n in gens]}
    import pandapower as pp

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        net = pp.from_json(str(base / "grid.json"))
    inter = {ld for ld, _ in FROM_OR + FROM_EX}
    loads = [(n, o) for n, o in zip(net.load.name, net.load.old_name, strict=False) if n not in inter]
    assert all(o.startswith("load_") for _, o in loads), "a non-interconnection load without a full-grid name"
    return {
        "load_names": list(net.load.name),
        "native_loads": loads,  # (env name, full-grid name)
        "gens": list(zip(net.gen.name, net.gen.old_name, strict=False)),
    }


def native_load(load_p: pd.DataFrame, names: dict, full_grid: bool = False) -> pd.Series:
    """The region's own consumption (no interconnection) per step, MW, from the env's load_p
    (env names) or from chronix2grid's raw output (`full_grid`: the full grid's names)."""
    return load_p[[o if full_grid else n for n, o in names["native_loads"]]].sum(axis=1)


def reference_level(env: dict) -> dict:
    """Regional load of the original data (Scenario_april_000): the band the set stays in."""
    base = ROOT / env["base"]
    names = element_names(env)
    ref = read_csv(base / "chronics" / env["reference_scenario"] / "load_p.csv.bz2")
    nat = native_load(ref, names)
    return {"mean": float(nat.mean()), "max": float(nat.max()), "total_mean": float(ref.sum(axis=1).mean())}


# ---------------------------------------------------------------------------------------- scan


def scan_one(args) -> dict:
    env, start_date, seed = args
    names = element_names(env)
    with tempfile.TemporaryDirectory() as tmp:
        raw = run_chronix2grid(input_case(env, Path(tmp) / "case"), start_date, env["weeks"], seed, "L", Path(tmp))
        nat = native_load(read_csv(raw / "load_p.csv.bz2"), names, full_grid=True)
    return {"start_date": start_date, "seed": seed, "native_mean_mw": round(float(nat.mean()), 1), "native_max_mw": round(float(nat.max()), 1)}


def candidates(env: dict) -> list[tuple[str, int]]:
    """Each scan: start dates every `every_days` from `first`, each with its own seed."""
    out = []
    for scan in env["scans"]:
        first = dt.date.fromisoformat(scan["first"])
        for i in range(scan["count"]):
            out.append(((first + dt.timedelta(days=i * scan["every_days"])).isoformat(), scan["seed_base"] + i))
    return out


def cmd_scan(env_name: str, jobs: int) -> None:
    plan = load_plan()
    env = plan[env_name]
    done = {(r["start_date"], r["seed"]) for r in env.get("scan", [])}
    todo = [(env, d, s) for d, s in candidates(env) if (d, s) not in done]
    with ProcessPoolExecutor(jobs) as pool:
        rows = env.get("scan", []) + list(pool.map(scan_one, todo))
    rows = sorted(rows, key=lambda r: (r["start_date"], r["seed"]))
    update_plan(env_name, reference_level_mw={k: round(v, 1) for k, v in reference_level(env).items()}, scan=rows)
    for r in rows:
        print(f"{r['start_date']} seed {r['seed']:>4}: native regional load mean {r['native_mean_mw']:7.1f} MW, max {r['native_max_mw']:7.1f}")


def in_band(env: dict, mean: float, peak: float) -> bool:
    """Filtered sets: the native load in the plan's band. Calibrated sets: the scaled load
    within the calibration's tolerance of the original's mean (scenarios of a month vary
    around the month's mean), its peak below the cap."""
    ref = env["reference_level_mw"]
    band = env.get("calibration", env)
    lo, hi = band["load_band"]
    return lo * ref["mean"] <= mean <= hi * ref["mean"] and peak <= band["peak_cap"] * ref["max"]


def month_scales(env: dict, scan: list[dict]) -> dict[str, float]:
    """Per month, the original's regional mean over chronix2grid's: the mean of the scanned
    candidates (each 4 weeks of native load, its own seed) that start in that month."""
    ref = env["reference_level_mw"]["mean"]
    by_month: dict[str, list[float]] = {}
    for r in scan:
        by_month.setdefault(r["start_date"][5:7], []).append(r["native_mean_mw"])
    return {m: round(ref / float(np.mean(v)), 4) for m, v in sorted(by_month.items())}


def slot_roles(env: dict, month: int, slots: list[dt.date]) -> list[str]:
    """The roles of a month's week slots: test at slot (month mod n), validation two slots on,
    training the others; a training slot that overlaps the reference scenario's dates (april_000
    is validation only) trades places with the test slot."""
    n = len(slots)
    roles = ["train"] * n
    roles[month % n] = "test"
    roles[(month + 2) % n] = "valid"
    ref_dir = ROOT / env["base"] / "chronics" / env["reference_scenario"]
    ref_start = dt.datetime.strptime((ref_dir / "start_datetime.info").read_text().strip(), "%Y-%m-%d %H:%M").date()
    ref_days = (len(read_csv(ref_dir / "load_p.csv.bz2")) + 287) // 288
    ref_end = ref_start + dt.timedelta(days=ref_days)
    days = env["weeks"] * 7
    for i, start in enumerate(slots):
        overlaps = start < ref_end and ref_start < start + dt.timedelta(days=days)
        if roles[i] == "train" and overlaps:
            t = roles.index("test")
            roles[i], roles[t] = "test", "train"
            if slots[t] < ref_end and ref_start < slots[t] + dt.timedelta(days=days):
                raise SystemExit(f"error: month {month + 1}: no slot layout keeps training off the reference scenario")
    return roles


def calibrated_scenarios(env: dict, scales: dict[str, float]) -> list[dict]:
    """Every month of `year`: week slots from days 1, 8, 15, 22 (no two slots overlap), one
    scenario per validation or test slot, `train_seeds` per training slot (other weather, same
    dates), each with its own chronix2grid seed and its month's scale."""
    out = []
    seed = env["seed_base"]
    for m in range(12):
        slots = [dt.date(env["year"], m + 1, 1 + 7 * k) for k in range(env["slots_per_month"])]
        for start, role in zip(slots, slot_roles(env, m, slots), strict=False):
            for _ in range(env["train_seeds"] if role == "train" else 1):
                out.append({"name": f"Scenario_{start.isoformat()}_s{seed}", "start_date": start.isoformat(), "seed": seed,
                            "role": role, "scale": scales[f"{m + 1:02d}"]})
                seed += 1
    return out


def cmd_select(env_name: str) -> None:
    """The plan's scenarios: the scanned candidates whose load lies in the band, or, for a
    calibrated set, the slots of every month with their month's scale."""
    plan = load_plan()
    env = plan[env_name]
    if "calibration" in env:
        ref = reference_level(env)
        env["reference_level_mw"] = {k: round(v, 1) for k, v in ref.items()}
        scales = month_scales(env, plan[env["calibration"]["scan_of"]]["scan"])
        scenarios = calibrated_scenarios(env, scales)
        update_plan(env_name, reference_level_mw=env["reference_level_mw"], month_scale=scales, scenarios=scenarios)
        roles = [sc["role"] for sc in scenarios]
        print(f"{len(scenarios)} scenarios: {roles.count('train')} train, {roles.count('valid')} valid, {roles.count('test')} test; "
              f"month scales {', '.join(f'{m}: {k}' for m, k in scales.items())}")
        return
    kept = [r for r in env["scan"] if in_band(env, r["native_mean_mw"], r["native_max_mw"])]
    n = env["count"]
    if len(kept) < n:
        raise SystemExit(f"error: only {len(kept)} candidates in the band, the plan wants {n}: scan more start dates")
    # evenly spaced over the season
    kept = [kept[round(i * (len(kept) - 1) / (n - 1))] for i in range(n)] if n > 1 else kept[:1]
    update_plan(env_name, scenarios=[{"name": f"Scenario_{r['start_date']}_s{r['seed']}", "start_date": r["start_date"], "seed": r["seed"]} for r in kept])
    months = sorted({r["start_date"][:7] for r in kept})
    print(f"{n} of {len(env['scan'])} candidates kept; months: {', '.join(months)}")


# ---------------------------------------------------------------------------------------- make


def full_grid_boundary_flows(case_dir: Path, raw: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Do-nothing AC power flow of the full grid over the raw scenario: p/q at the region's end
    of each boundary line, one row per chronics row (Grid2Op's observation of that row)."""
    import grid2op
    from grid2op.Chronics import GridStateFromFileWithForecasts, Multifolder
    from grid2op.Parameters import Parameters
    from lightsim2grid import LightSimBackend

    with tempfile.TemporaryDirectory() as tmp:
        env_dir = Path(tmp) / "full"
        (env_dir / "chronics").mkdir(parents=True)
        for f in ("grid.json", "prods_charac.csv", "config.py"):
            shutil.copy(case_dir / f, env_dir / f)
        os.symlink(raw, env_dir / "chronics" / "0000")
        param = Parameters()
        param.NO_OVERFLOW_DISCONNECTION = True
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = grid2op.make(str(env_dir), backend=LightSimBackend(), param=param,
                               chronics_class=Multifolder, data_feeding_kwargs={"gridvalueClass": GridStateFromFileWithForecasts})
        idx = {n: i for i, n in enumerate(env.name_line)}
        or_ids = [idx[ln] for _, ln in FROM_OR]
        ex_ids = [idx[ln] for _, ln in FROM_EX]
        obs = env.reset()
        p, q = [], []
        done = False
        while True:
            p.append(np.concatenate([obs.p_or[or_ids], obs.p_ex[ex_ids]]))
            q.append(np.concatenate([obs.q_or[or_ids], obs.q_ex[ex_ids]]))
            if done:
                break
            obs, _, done, info = env.step(env.action_space({}))
            if done and info.get("exception"):
                raise RuntimeError(f"full-grid do-nothing power flow failed at step {env.nb_time_step}: {info['exception']}")
        n_rows = len(read_csv(raw / "load_p.csv.bz2"))
        env.close()
    if len(p) != n_rows:
        raise RuntimeError(f"full-grid do-nothing played {len(p)} observations for {n_rows} rows")
    loads = [ld for ld, _ in FROM_OR + FROM_EX]
    return pd.DataFrame(np.round(p, DECIMALS), columns=loads), pd.DataFrame(np.round(q, DECIMALS), columns=loads)


def write_csv(df: pd.DataFrame, path: Path) -> None:
    # bz2 of the text, compresslevel 9 (pandas' default): the same numbers give the same bytes
    text = df.to_csv(sep=";", index=False, lineterminator="\n")
    path.write_bytes(bz2.compress(text.encode(), 9))


def dispatch_shares(env: dict) -> dict:
    """Each dispatchable unit's share of the dispatchable production in the original chronics.

    chronix2grid's dispatch is a copper-plate merit order: with the sandbox's costs the nuclear
    unit runs at its 140 MW cap, with equal costs the split is arbitrary. The sandbox's units
    share the load about equally; the dispatched total is re-shared in the original's shares."""
    base = ROOT / env["base"]
    prods = pd.read_csv(base / "prods_charac.csv")
    units = [n for n, t in zip(prods["name"], prods["type"], strict=False) if t in ("nuclear", "thermal", "hydro")]
    ref = pd.concat([read_csv(d / "prod_p.csv.bz2") for d in sorted((base / "chronics").iterdir())])[units].sum()
    return {u: float(ref[u] / ref.sum()) for u in units}


def write_scenario(env: dict, case: Path, raw: Path, out: Path) -> dict:
    """The env's chronics from chronix2grid's raw output: the env's columns in the env's order,
    the region's interconnection loads from the full grid's flows (WCCI), the original's
    maintenance parameters (Grid2Op draws maintenance per seed)."""
    names = element_names(env)
    inter = full_grid_boundary_flows(case, raw) if "region" in env else None
    out.mkdir(parents=True, exist_ok=True)
    gen_new = [n for n, _ in names["gens"]]
    gen_old = [o for _, o in names["gens"]]
    shares = dispatch_shares(env) if env.get("reshare_dispatch") else None
    for kind in ("prod_p", "prod_v", "prod_p_forecasted"):
        df = read_csv(raw / f"{kind}.csv.bz2")[gen_old]
        df.columns = gen_new
        if shares is not None and kind != "prod_v":
            total = df[list(shares)].sum(axis=1)
            for g, w in shares.items():
                df[g] = (total * w).round(1)
        if kind != "prod_v" and "calibration" in env:
            # scaled renewables stay within the env's Pmax (the region's slack takes the rest)
            pmax = pd.read_csv(ROOT / env["base"] / "prods_charac.csv").set_index("name")
            for g in gen_new:
                if pmax.loc[g, "type"] in ("wind", "solar"):
                    df[g] = df[g].clip(upper=float(pmax.loc[g, "Pmax"]))
        write_csv(df, out / f"{kind}.csv.bz2")
    if (ROOT / env["base"] / "chronics" / env["reference_scenario"] / "prod_v_forecasted.csv.bz2").exists():
        # chronix2grid writes no voltage forecast; its set-points are constant
        shutil.copy(out / "prod_v.csv.bz2", out / "prod_v_forecasted.csv.bz2")
    nat_new = [n for n, _ in names["native_loads"]]
    nat_old = [o for _, o in names["native_loads"]]
    for kind in ("load_p", "load_q", "load_p_forecasted", "load_q_forecasted"):
        df = read_csv(raw / f"{kind}.csv.bz2")[nat_old]
        df.columns = nat_new
        if inter is not None:
            flows = inter[0] if kind.startswith("load_p") else inter[1]
            # the forecast of a boundary flow is the next row's flow (Create_chronics_subnet.py)
            vals = flows.values if "forecasted" not in kind else np.roll(flows.values, -1, axis=0)
            for j, ld in enumerate(flows.columns):
                df[ld] = vals[:, j]
        write_csv(df[names["load_names"]], out / f"{kind}.csv.bz2")
    for f in ("start_datetime.info", "time_interval.info"):
        shutil.copy(raw / f, out / f)
    meta = ROOT / env["base"] / "chronics" / env["reference_scenario"] / "maintenance_meta.json"
    if meta.exists():
        shutil.copy(meta, out / "maintenance_meta.json")
    nat = native_load(read_csv(out / "load_p.csv.bz2"), names)
    return {"native_mean_mw": round(float(nat.mean()), 1), "native_max_mw": round(float(nat.max()), 1), "rows": len(nat)}


def make_one(args) -> dict:
    env, sc = args
    out = ROOT / env["out"] / "chronics" / sc["name"]
    with tempfile.TemporaryDirectory() as tmp:
        case = input_case(env, Path(tmp) / "case", sc.get("scale", 1.0))
        raw = run_chronix2grid(case, sc["start_date"], env["weeks"], sc["seed"], "LRT", Path(tmp))
        stats = write_scenario(env, case, raw, out)
    if not in_band(env, stats["native_mean_mw"], stats["native_max_mw"]):
        shutil.rmtree(out)
        raise RuntimeError(f"{sc['name']}: regional load {stats} outside the band; the scan and the full run disagree")
    print(f"{sc['name']}: {stats['rows']} rows, native regional load mean {stats['native_mean_mw']} MW", flush=True)
    return {"name": sc["name"], **stats}


def env_folder(env: dict) -> None:
    """The generated env folder: the original's files, its own chronics/."""
    base, out = ROOT / env["base"], ROOT / env["out"]
    (out / "chronics").mkdir(parents=True, exist_ok=True)
    for f in base.iterdir():
        if f.is_file():
            shutil.copy(f, out / f.name)


def cmd_make(env_name: str, only: list[str], jobs: int) -> None:
    plan = load_plan()
    env = plan[env_name]
    env_folder(env)
    todo = [sc for sc in env["scenarios"] if not only or sc["name"] in only]
    unknown = set(only) - {sc["name"] for sc in env["scenarios"]}
    if unknown:
        raise SystemExit(f"error: {PLAN}: no scenario {sorted(unknown)} in {env_name}")
    with ProcessPoolExecutor(jobs) as pool:
        for _ in pool.map(make_one, [(env, sc) for sc in todo]):
            pass


def cmd_splits(env_name: str) -> None:
    """train/splits.json entry of the generated env: disjoint sets of whole scenarios. Of the
    scenarios in date order, every `split_every`-th (from offset 2) is a test scenario and every
    `split_every`-th from offset 5 a validation one, so that both span the season; the rest are
    training scenarios, played as windows from every day's midnight. Test episode i has seed i,
    validation episode i seed 100 + i."""
    env = load_plan()[env_name]
    names = [sc["name"] for sc in sorted(env["scenarios"], key=lambda sc: (sc["start_date"], sc["seed"]))]
    if "calibration" in env:
        role = {sc["name"]: sc["role"] for sc in env["scenarios"]}
        test, valid = [n for n in names if role[n] == "test"], [n for n in names if role[n] == "valid"]
    else:
        k = env["split_every"]
        test = names[2::k]
        valid = names[5::k]
    train = [n for n in names if n not in test and n not in valid]
    rows = env["weeks"] * 7 * 288 - 1
    w = env["train_window"]
    # one maintenance seed per episode: with one seed for all, Grid2Op draws the same maintenance
    # days in every scenario of a month
    full = lambda n, seed: {"scenario": n, "start": 0, "max_steps": rows - 1, "seed": seed, "stress": 1.0}  # noqa: E731
    # calibrated sets: every test scenario with `test_repeats` seeds (one episode per seed, each
    # its own maintenance draw), validation the same from seed 100; training at the stress margin
    reps_test, reps_valid = env.get("test_repeats", 1), env.get("valid_repeats", 1)
    entry = {
        "mask": env["goal_mask"],
        "train": {"scenarios": train, "starts": list(range(0, rows - w, 288)), "max_steps": w, "random_seed": True,
                  "stress": env.get("train_stress", [1.0])},
        "valid": [full(n, 100 + r * len(valid) + i) for r in range(reps_valid) for i, n in enumerate(valid)],
        "test": [full(n, r * len(test) + i) for r in range(reps_test) for i, n in enumerate(test)],
    }
    path = ROOT / "train" / "splits.json"
    splits = json.loads(path.read_text())
    splits[Path(env["out"]).name] = entry
    path.write_text(json.dumps(splits, indent=2) + "\n")
    print(f"{path.relative_to(ROOT)}: {Path(env['out']).name}: {len(train)} train, {len(valid)} valid, {len(test)} test scenarios")


def cmd_table(env_name: str) -> None:
    """The provenance table of data/README.md: per scenario its date, seed, split, regional
    load (from the committed files) and do-nothing survival in Grid2Op with seed 0 (from
    tools/scenarios/survey_<env>.json, written by tools/reference/generated.py survey)."""
    env = load_plan()[env_name]
    out_name = Path(env["out"]).name
    split = json.loads((ROOT / "train" / "splits.json").read_text())[out_name]
    role = {n: "train" for n in split["train"]["scenarios"]}
    role.update({e["scenario"]: "valid" for e in split["valid"]})
    role.update({e["scenario"]: "test" for e in split["test"]})
    survey = json.loads((Path(__file__).resolve().parent / f"survey_{out_name}.json").read_text())
    steps = {r["scenario"]: (r["steps_played"], r["max_steps"]) for r in survey["runs"]}
    bare = {r["scenario"]: r["steps_played_without_maintenance"] for r in survey["runs"]}
    names = element_names(env)
    print("| scenario | chronix2grid seed | split | regional load mean / max MW | do-nothing steps, seed 0 | without maintenance |")
    print("|---|---:|---|---|---:|---:|")
    for sc in sorted(env["scenarios"], key=lambda sc: sc["start_date"]):
        load = native_load(read_csv(ROOT / env["out"] / "chronics" / sc["name"] / "load_p.csv.bz2"), names)
        played, total = steps[sc["name"]]
        print(f"| {sc['name']} | {sc['seed']} | {role[sc['name']]} | {load.mean():.0f} / {load.max():.0f} | {played} / {total} | {bare[sc['name']]} |")
    finished = sum(p == t for p, t in steps.values())
    by = {r: [steps[n] for n, x in role.items() if x == r] for r in ("train", "valid", "test")}
    print(f"\ndo-nothing finishes {finished} of {len(steps)} scenarios ({100 * finished / len(steps):.0f} %); mean survival "
          f"{100 * np.mean([p / t for p, t in steps.values()]):.1f} % of the steps; "
          + "; ".join(f"{r}: {sum(p == t for p, t in v)}/{len(v)} finished, {100 * np.mean([p / t for p, t in v]):.1f} % of steps" for r, v in by.items()))


def cmd_calibration(env_name: str) -> None:
    """data/README.md's calibration table: per month, the scale, chronix2grid's native regional
    mean (the scan), and the committed scenarios' regional mean and peak against the original's."""
    plan = load_plan()
    env = plan[env_name]
    if "calibration" not in env:
        raise SystemExit(f"error: {env_name} is not a calibrated set")
    names = element_names(env)
    ref = env["reference_level_mw"]
    native: dict[str, list[float]] = {}
    for r in plan[env["calibration"]["scan_of"]]["scan"]:
        native.setdefault(r["start_date"][5:7], []).append(r["native_mean_mw"])
    print(f"| month | scale | chronix2grid mean MW | scenarios | regional mean MW (× {env['reference_scenario']}) | peak MW (× its peak) |")
    print("|---|---:|---:|---:|---:|---:|")
    for m, k in env["month_scale"].items():
        scs = [sc for sc in env["scenarios"] if sc["start_date"][5:7] == m]
        loads = [native_load(read_csv(ROOT / env["out"] / "chronics" / sc["name"] / "load_p.csv.bz2"), names) for sc in scs]
        mean = float(np.mean([x.mean() for x in loads]))
        peak = float(np.max([x.max() for x in loads]))
        print(f"| {m} | {k:.3f} | {np.mean(native[m]):.0f} | {len(scs)} | {mean:.0f} ({mean / ref['mean']:.2f}) | {peak:.0f} ({peak / ref['max']:.2f}) |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("command", choices=["scan", "select", "make", "splits", "table", "calibration"])
    ap.add_argument("env", help="an entry of tools/scenarios/plan.json")
    ap.add_argument("--only", nargs="*", default=[], help="make: these scenarios only")
    ap.add_argument("--jobs", type=int, default=1)
    a = ap.parse_args()
    if a.env not in load_plan():
        raise SystemExit(f"error: {PLAN}: no entry `{a.env}`")
    if a.command == "scan":
        cmd_scan(a.env, a.jobs)
    elif a.command == "select":
        cmd_select(a.env)
    elif a.command == "splits":
        cmd_splits(a.env)
    elif a.command == "table":
        cmd_table(a.env)
    elif a.command == "calibration":
        cmd_calibration(a.env)
    else:
        cmd_make(a.env, a.only, a.jobs)


if __name__ == "__main__":
    main()
