"""Checks of the committed generated scenario sets (data/*_generated, data/l2rpn_wcci_2020_year)
against their plan, without regenerating them: every scenario of tools/scenarios/plan.json is
there and nothing else, the files have the env's columns in the env's order and the rows of the
plan's length, the regional load lies in the plan's band (a calibrated set: within its tolerance
of the original's), the maintenance parameters are the original's, every scenario loads and
steps in real Grid2Op 1.12.6 (LightSimBackend), and in a calibrated set no validation or test
scenario, nor the original's reference scenario, overlaps a training scenario in time.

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

    def test_no_held_out_scenario_overlaps_a_training_one_in_time(self):
        import json

        splits = json.loads((generate.ROOT / "train" / "splits.json").read_text())
        for _name, env in self.each_env():
            if "calibration" not in env:
                continue
            split = splits[Path(env["out"]).name]
            days = dt.timedelta(days=env["weeks"] * 7)
            start = {sc["name"]: dt.date.fromisoformat(sc["start_date"]) for sc in env["scenarios"]}
            train = [start[n] for n in split["train"]["scenarios"]]
            held = {e["scenario"] for e in split["valid"] + split["test"]}
            self.assertEqual(len(train) + len(held), len(env["scenarios"]), "every scenario in exactly one split")
            ref_dir = generate.ROOT / env["base"] / "chronics" / env["reference_scenario"]
            ref_start = dt.datetime.strptime((ref_dir / "start_datetime.info").read_text().strip(), "%Y-%m-%d %H:%M").date()
            ref_days = dt.timedelta(days=(len(generate.read_csv(ref_dir / "load_p.csv.bz2")) + 287) // 288)
            for n, s0 in [(n, start[n]) for n in sorted(held)] + [(env["reference_scenario"], ref_start)]:
                length = ref_days if n == env["reference_scenario"] else days
                for t in train:
                    self.assertFalse(s0 < t + days and t < s0 + length, f"{n} ({s0}) overlaps a training scenario starting {t}")
            months = {start[e["scenario"]].month for e in split["test"]}
            self.assertEqual(months, set(range(1, 13)), "every month in the test split")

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
