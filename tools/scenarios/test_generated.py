"""Checks of the committed generated scenario sets (data/*_generated) against their plan, without
regenerating them: every scenario of tools/scenarios/plan.json is there and nothing else, the
files have the env's columns in the env's order and the rows of the plan's length, the regional
load lies in the plan's band, the maintenance parameters are the original's, and every scenario
loads and steps in real Grid2Op 1.12.6 (LightSimBackend).

    .venv/bin/python -m unittest tools/scenarios/test_generated.py
"""
import datetime as dt
import sys
import unittest
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import generate  # noqa: E402

FILES = ["load_p", "load_q", "prod_p", "prod_v", "load_p_forecasted", "load_q_forecasted", "prod_p_forecasted"]


class GeneratedSets(unittest.TestCase):
    plan = {k: v for k, v in generate.load_plan().items() if not k.startswith("_")}

    def each_env(self):
        for name, env in self.plan.items():
            with self.subTest(env=name):
                yield name, env

    def test_every_planned_scenario_and_nothing_else(self):
        for _, env in self.each_env():
            on_disk = sorted(p.name for p in (generate.ROOT / env["out"] / "chronics").iterdir() if p.is_dir())
            self.assertEqual(on_disk, sorted(sc["name"] for sc in env["scenarios"]))

    def test_env_files_are_the_originals(self):
        for _, env in self.each_env():
            for f in (generate.ROOT / env["base"]).iterdir():
                if f.is_file():
                    self.assertEqual((generate.ROOT / env["out"] / f.name).read_bytes(), f.read_bytes(), f.name)

    def test_columns_rows_dates_and_load_level(self):
        for _, env in self.each_env():
            names = generate.element_names(env)
            gens = [n for n, _ in names["gens"]]
            rows = env["weeks"] * 7 * 288 - 1  # chronix2grid drops the last row of the period
            ref_dir = generate.ROOT / env["base"] / "chronics" / env["reference_scenario"]
            for sc in env["scenarios"]:
                d = generate.ROOT / env["out"] / "chronics" / sc["name"]
                for kind in FILES + (["prod_v_forecasted"] if (ref_dir / "prod_v_forecasted.csv.bz2").exists() else []):
                    df = generate.read_csv(d / f"{kind}.csv.bz2")
                    expected = names["load_names"] if kind.startswith("load") else gens
                    self.assertEqual(list(df.columns), expected, f"{sc['name']}/{kind}: columns")
                    self.assertEqual(len(df), rows, f"{sc['name']}/{kind}: rows")
                    self.assertFalse(df.isna().any().any(), f"{sc['name']}/{kind}: empty cells")
                start = (d / "start_datetime.info").read_text().strip()
                self.assertEqual(dt.datetime.strptime(start, "%Y-%m-%d %H:%M").date().isoformat(), sc["start_date"], sc["name"])
                self.assertEqual((d / "time_interval.info").read_text().strip(), "00:05")
                load = generate.native_load(generate.read_csv(d / "load_p.csv.bz2"), names)
                self.assertTrue(generate.in_band(env, float(load.mean()), float(load.max())),
                                f"{sc['name']}: regional load mean {load.mean():.1f} max {load.max():.1f} outside the band")
                meta = ref_dir / "maintenance_meta.json"
                if meta.exists():
                    self.assertEqual((d / "maintenance_meta.json").read_bytes(), meta.read_bytes())

    def test_every_scenario_loads_in_grid2op(self):
        import grid2op
        from lightsim2grid import LightSimBackend

        for _, env in self.each_env():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                g2op = grid2op.make(str(generate.ROOT / env["out"]), backend=LightSimBackend())
            ids = [str(p).rstrip("/").split("/")[-1] for p in g2op.chronics_handler.subpaths]
            self.assertEqual(sorted(ids), sorted(sc["name"] for sc in env["scenarios"]))
            for i, name in enumerate(ids):
                g2op.set_id(i)
                obs = g2op.reset(seed=0)
                self.assertEqual(g2op.max_episode_duration(), env["weeks"] * 7 * 288 - 2, name)
                _, _, done, info = g2op.step(g2op.action_space({}))
                self.assertFalse(info["exception"], f"{name}: {info['exception']}")
                self.assertGreater(obs.load_p.sum(), 0.0, name)
            g2op.close()


if __name__ == "__main__":
    unittest.main()
