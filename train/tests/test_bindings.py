"""The Python bindings against real Grid2Op and against themselves.

    .venv/bin/python -m unittest discover -s train/tests -t .
"""
import json
import pathlib
import tempfile
import types
import unittest
import warnings

import gridagent_py
import numpy as np

from train.data import ROOT, to_state
from train.gym_env import GridEnv

CASE14 = ROOT / "data" / "l2rpn_case14_sandbox"
CASE5 = ROOT / "data" / "rte_case5_example"
META14 = (ROOT / "agent/tests/fixtures/test_policy_l2rpn_case14_sandbox/model.json").read_text()


class GymWrapper(unittest.TestCase):
    def test_episode_runs_to_the_end_of_its_data(self):
        env = GridEnv(CASE14)
        obs, info = env.reset(seed=0, options={"scenario": "0000", "max_steps": 50})
        self.assertEqual(obs["rho"].shape, (20,))
        self.assertEqual(obs["topo_vect"].dtype, np.int32)
        self.assertEqual(len(obs["topo_vect"]), env.dim_topo)
        steps = 0
        while True:
            obs, reward, terminated, truncated, info = env.step({})
            steps += 1
            if terminated or truncated:
                break
        self.assertEqual(steps, 50)
        self.assertTrue(truncated and not terminated, info)
        self.assertGreaterEqual(info["score_cost"], 0.0)

    def test_stress_makes_case14_fail(self):
        env = GridEnv(CASE14)
        env.reset(seed=0, options={"scenario": "0000", "stress": 1.2})
        for _ in range(600):
            _, _, terminated, truncated, info = env.step(None)
            if terminated or truncated:
                break
        self.assertTrue(terminated, "do-nothing survives the stressed case14")
        self.assertEqual(info["game_over"]["kind"], "power_flow")

    def test_simulate_changes_nothing_and_sees_a_split(self):
        env = GridEnv(CASE14)
        obs, _ = env.reset(seed=0, options={"scenario": "0001"})
        before = env.observation_json()
        # split substation 1 (6 elements) 3 / 3
        split = {"set_bus": {"substations_id": [[1, [1, 1, 1, 2, 2, 2]]]}}
        sim_obs, _, done, info = env.simulate(split)
        self.assertFalse(done, info)
        # sub_info of case14 starts 3, 6: substation 1 is positions 3..8
        self.assertEqual(sim_obs["topo_vect"][3:9].tolist(), [1, 1, 1, 2, 2, 2])
        self.assertEqual(env.observation_json(), before)
        self.assertFalse(np.allclose(sim_obs["rho"], obs["rho"]))

    def test_bad_action_is_a_clear_error(self):
        env = GridEnv(CASE14)
        env.reset(seed=0, options={"scenario": "0000"})
        with self.assertRaises(ValueError) as e:
            env.step({"set_bus": {"substations_id": [[99, [1]]]}})
        self.assertIn("99", str(e.exception))


class FeaturesAreTheAgentsOwn(unittest.TestCase):
    def test_feature_extractor_equals_the_training_simulator(self):
        env = GridEnv(CASE14, meta_json=META14)
        sim = gridagent_py.SmaacSim(str(CASE14), META14)
        n, f, _ = sim.shapes
        s = to_state(sim.reset("0000"), n, f)
        obs, _ = env.reset(seed=0, options={"scenario": "0000"})
        np.testing.assert_array_equal(obs["smaac"]["features"], s[0])
        np.testing.assert_array_equal(obs["smaac"]["adjacency"], s[1])
        np.testing.assert_array_equal(obs["smaac"]["topology"], s[2])

    def test_features_of_a_real_grid2op_observation(self):
        import grid2op
        from lightsim2grid import LightSimBackend
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            g2 = grid2op.make(str(CASE14), backend=LightSimBackend())
        g2.set_id(0)
        g2.seed(0)
        g2_obs = g2.reset()
        ours = GridEnv(CASE14, meta_json=META14)
        obs, _ = ours.reset(seed=0, options={"scenario": "0000"})
        np.testing.assert_allclose(obs["rho"], g2_obs.rho, atol=1e-5)
        np.testing.assert_array_equal(obs["topo_vect"], g2_obs.topo_vect)
        fx = gridagent_py.FeatureExtractor(str(CASE14), META14)
        n, f = fx.shapes
        x, a, t = to_state(fx.observe_json(json.dumps(g2_obs.to_json())), n, f)
        np.testing.assert_allclose(x, obs["smaac"]["features"], atol=1e-4)
        np.testing.assert_array_equal(a, obs["smaac"]["adjacency"])
        for _ in range(5):
            g2_obs, *_ = g2.step(g2.action_space({}))
            obs, *_ = ours.step({})
            np.testing.assert_allclose(obs["rho"], g2_obs.rho, atol=1e-5)


class Training(unittest.TestCase):
    def run_trainer(self, workers, recovery_rho=None, demo_prob=0.0, config=None):
        from train.loop import Trainer
        with tempfile.TemporaryDirectory() as d:
            args = types.SimpleNamespace(env=str(CASE5), updates=20, out=d, seed=0, device="cpu", threads=1, valid_every=10,
                                         checkpoint_every=10, learn_start=64,
                                         config=json.dumps({"width": 16, "heads": 2, "batch": 16} | (config or {})),
                                         param=None, resume=False, save_replay=False, workers=workers,
                                         reconnection="any", recovery_rho=recovery_rho, demo_prob=demo_prob)
            t = Trainer(args)
            self.assertEqual(t.meta["thresholds"].get("recovery_rho"), recovery_rho)
            best = t.train()
            self.assertTrue(pathlib.Path(best).exists())
            self.assertEqual(t.agent.updates, 20)
            valid = (pathlib.Path(d) / "valid_log.csv").read_text().splitlines()
            self.assertEqual(len(valid), 3, valid)  # header + updates 10 and 20
            if (config or {}).get("demo_fixed"):
                # one goal for every demonstration, the one demo.json records
                written = json.loads((pathlib.Path(d) / "demo.json").read_text())
                self.assertEqual(written["goal"], t.fixed_demo)
                n = len(t.replay)
                shown = t.replay.g[:n][t.replay.e[:n] > 0]
                self.assertGreater(len(shown), 0)
                np.testing.assert_allclose(shown, np.tile(np.asarray(t.fixed_demo, np.float32), (len(shown), 1)), atol=1e-3)
            return t.counters

    def test_sequential_and_parallel_rollouts(self):
        one = self.run_trainer(1)
        two = self.run_trainer(2, recovery_rho=0.8, demo_prob=1.0)
        self.assertGreater(one["env_steps"], 0)
        self.assertGreater(two["env_steps"], 0)
        self.assertEqual(one["demonstrations"], 0)
        # case5's first states have a cheaper safe split: every episode starts with it
        self.assertGreater(two["demonstrations"], 0)

    def test_consistent_demonstrations(self):
        counters = self.run_trainer(1, demo_prob=1.0, config={"demo_fixed": True})
        self.assertGreater(counters["demonstrations"], 0)

    def test_demonstrator_goal(self):
        meta = json.loads((ROOT / "models/l2rpn_wcci_2020/model.json").read_text())
        sim = gridagent_py.SmaacSim(str(ROOT / "data/l2rpn_wcci_2020"), json.dumps(meta))
        sim.reset("Scenario_april_000", seed=0, start=864, max_steps=20, stress=1.2)
        goal, rel = sim.demonstrator_goal()
        self.assertEqual(len(goal), meta["goal"]["dim"])
        self.assertLess(rel, 0.0)
        self.assertTrue(all(abs(abs(v) - 0.8) < 1e-6 for v in goal))  # float32 ±0.8
        # one substation changed from the all-bus-1 start: its entries only
        on2 = [i for i, v in enumerate(goal) if v > 0]
        offsets = meta["goal"]["offsets"] + [meta["goal"]["dim"]]
        subs = {max(j for j, o in enumerate(offsets[:-1]) if o <= i) for i in on2}
        self.assertEqual(len(subs), 1, on2)
        # nothing safe below max rho 0: no demonstration
        self.assertIsNone(sim.demonstrator_goal(safe_rho=0.0))
        # ... or, with keep, the current topology (all on bus 1 here)
        keep, rel = sim.demonstrator_goal(safe_rho=0.0, keep=True)
        self.assertEqual(rel, 0.0)
        self.assertTrue(all(abs(v + 0.8) < 1e-6 for v in keep))
        # looking ahead to the window's end: a change that beats the reconnection rule alone
        ahead = sim.demonstrator_goal(horizon=20)
        self.assertTrue(ahead is None or len(ahead[0]) == meta["goal"]["dim"])

    def test_search_demonstrator(self):
        # case14's first state is not in hazard (max rho 0.80): no demonstration, or with keep
        # the current topology
        sim = gridagent_py.SmaacSim(str(CASE14), META14)
        sim.reset("0000", seed=0)
        self.assertIsNone(sim.search_goal(keep=False))
        self.assertEqual(sim.search_goal(), sim.current_goal())
        # case5's is (max rho 0.90): what greedy plays there, a change of topology
        meta = json.loads((ROOT / "agent/tests/fixtures/test_policy_rte_case5_example/model.json").read_text())
        sim = gridagent_py.SmaacSim(str(CASE5), json.dumps(meta))
        sim.reset("00", seed=0)
        goal = sim.search_goal(keep=False)
        self.assertEqual(len(goal), meta["goal"]["dim"])
        self.assertTrue(all(abs(abs(v) - 0.8) < 1e-6 for v in goal))
        self.assertNotEqual(goal, sim.current_goal())
        # the trainer uses it with {"demonstrator": "search"}
        counters = self.run_trainer(1, demo_prob=1.0, config={"demonstrator": "search"})
        self.assertGreater(counters["demonstrations"], 0)

    def test_consistent_demonstrator(self):
        from train.demo import consistent_goal, play_fixed_goal, training_windows
        meta = json.loads((ROOT / "models/l2rpn_wcci_2020/model.json").read_text())
        env_dir = str(ROOT / "data/l2rpn_wcci_2020")
        sim = gridagent_py.SmaacSim(env_dir, json.dumps(meta))
        split = {"train": {"scenarios": ["Scenario_april_000"], "starts": [0, 864], "max_steps": 48, "stress": [1.0]}}

        def reference(w):
            return gridagent_py.score_reference(env_dir, w["scenario"], seed=w["seed"], start=w["start"], max_steps=w["max_steps"],
                                                stress=w["stress"])

        goal, report = consistent_goal(sim, split, reference, log=lambda _: None)
        self.assertEqual(report["windows"], 2)
        self.assertGreater(report["candidates"], 0)
        # a goal is only returned when it beats the start topology's on the windows it was chosen on
        self.assertIsNotNone(goal, report)
        self.assertGreater(report["best"], report["rule_alone"])
        self.assertEqual(len(goal), meta["goal"]["dim"])
        self.assertEqual(report["bus2"], [i for i, v in enumerate(goal) if v > 0])
        # it is one of the first states' candidates, and replaying it gives the reported score
        windows = training_windows(split)
        self.assertEqual([w["start"] for w in windows], [0, 864])
        firsts = []
        for w in windows:
            sim.reset(w["scenario"], seed=w["seed"], start=w["start"], max_steps=w["max_steps"], stress=w["stress"])
            self.assertTrue(all(abs(v + 0.8) < 1e-6 for v in sim.current_goal()), "windows start meshed")
            firsts += [np.round(g, 4).tolist() for g, _ in sim.change_candidates()]
        self.assertIn(np.round(goal, 4).tolist(), firsts)
        replay = np.mean([play_fixed_goal(sim, w, goal, reference) for w in windows])
        self.assertAlmostEqual(replay, report["best"], places=2)
        # nothing is safe below max rho 0: no candidate, no demonstration
        none, report = consistent_goal(sim, split, reference, safe_rho=0.0, log=lambda _: None)
        self.assertIsNone(none)
        self.assertEqual(report["candidates"], 0)


if __name__ == "__main__":
    unittest.main()


class RustOwnsTheRules(unittest.TestCase):
    """What Rust computes is read through the bindings, not recomputed in Python."""

    def test_split_is_the_rust_reader(self):
        from train.data import SPLITS_FILE, split_of
        raw = json.loads(SPLITS_FILE.read_text())["l2rpn_wcci_2020_generated"]
        split = split_of(ROOT / "data" / "l2rpn_wcci_2020_generated")
        self.assertEqual(split["train"]["scenarios"], raw["train"]["scenarios"])
        self.assertEqual(split["test"], raw["test"])
        # defaults filled in where the file leaves them out
        self.assertEqual(split_of(CASE14)["train"]["random_seed"], False)
        with self.assertRaises(SystemExit) as e:
            split_of(ROOT / "data" / "no_such_env")
        self.assertIn("no split for no_such_env", str(e.exception))

    def test_episode_costs_and_reconnection_come_from_rust(self):
        env = gridagent_py.Env(str(CASE14))
        env.reset("0000", max_steps=30)
        self.assertEqual(json.loads(env.reconnection()), {})
        env.step(json.dumps({"set_line_status": [[3, -1]]}))
        # in cooldown: nothing yet; the rule puts it back once it may
        steps, back = 1, None
        while back is None:
            a = json.loads(env.reconnection())
            if a:
                back = a
                break
            env.step("{}")
            steps += 1
        self.assertEqual(set(back), {"set_bus"}, back)
        _, _, done, _ = env.step(json.dumps(back))
        steps += 1
        self.assertTrue(json.loads(env.observation_json())["line_status"][3])
        costs = json.loads(env.episode_costs_json())
        self.assertEqual(costs["steps_played"], steps)
        self.assertEqual(len(costs["costs"]), steps)
        ref = gridagent_py.score_reference(str(CASE14), "0000", max_steps=30)
        while not done:
            _, _, done, _ = env.step("{}")
        self.assertTrue(-100 <= gridagent_py.l2rpn_score(ref, env.episode_costs_json()) <= 100)
        env.reset("0000", max_steps=30)
        self.assertEqual(json.loads(env.episode_costs_json())["steps_played"], 0)
