"""The imitation learner (train/clone.py): its configuration table, soft targets, the exported
policy's goal composition and margin, and a tiny run exported and checked in ONNX Runtime.

    .venv/bin/python -m unittest train.tests.test_clone
"""
import argparse
import csv
import io
import json
import pathlib
import shutil
import tempfile
import unittest

import numpy as np
import torch

from train.clone import VALUE, Cloner, ConfigPolicy, Configs, Samples, load_policy
from train.data import ROOT, split_of

CASE14 = ROOT / "data" / "l2rpn_case14_sandbox"


class Table(unittest.TestCase):
    def setUp(self):
        # two substations: entries 0-1 drive sub 3, entries 2-4 sub 7
        self.c = Configs([(10, 3), (11, 3), (20, 7), (21, 7), (22, 7)])
        self.cur = np.array([-VALUE, -VALUE, VALUE, -VALUE, -VALUE], np.float32)

    def test_a_change_of_one_substation_is_one_configuration_and_composes_back(self):
        self.assertEqual(self.c.class_of(self.cur, self.cur), 0)
        target = self.cur.copy()
        target[3:] = VALUE
        k = self.c.class_of(self.cur, target)
        self.assertEqual(k, 1)
        self.assertEqual(self.c.class_of(self.cur, target), 1, "the same change is the same class")
        np.testing.assert_array_equal(self.c.goal(k, self.cur), target)
        # from another topology the configuration sets the same buses at sub 7 and keeps sub 3
        other = np.array([VALUE, -VALUE, -VALUE, -VALUE, -VALUE], np.float32)
        np.testing.assert_array_equal(self.c.goal(k, other), np.float32([VALUE, -VALUE, VALUE, VALUE, VALUE]))
        both = target.copy()
        both[0] = VALUE
        self.assertIsNone(self.c.class_of(self.cur, both), "two substations at once is no configuration")

    def test_the_exported_module_composes_what_the_table_says_and_respects_the_margin(self):
        target = self.cur.copy()
        target[3:] = VALUE
        k = self.c.class_of(self.cur, target)

        class Fixed(torch.nn.Module):
            def __init__(self, logits):
                super().__init__()
                self.logits_ = torch.tensor([logits])

            def forward(self, h, topo, bias):
                return self.logits_.expand(topo.shape[0], -1)

        class NoEncoder(torch.nn.Module):
            def forward(self, x, bias):
                return x

        nodes = self.c.nodes
        topo = torch.zeros(1, 30)
        topo[0, 20] = 1.0  # entry 2 on bus 2, as `cur`
        for margin, want in [(0.0, target), (1.5, self.cur), (0.5, target)]:
            p = ConfigPolicy(NoEncoder(), Fixed([0.0, 1.0]), self.c.table(), nodes, margin)
            adj = torch.eye(30).unsqueeze(0)
            got = p(torch.zeros(1, 30, 4), adj, topo).squeeze(0).numpy()
            np.testing.assert_allclose(got, want, err_msg=f"margin {margin}")
        self.assertEqual(k, 1)


class SoftTargets(unittest.TestCase):
    def test_weights_follow_simulated_max_rho_and_refused_candidates_get_none(self):
        s = Samples(2)
        st = (np.zeros((2, 3), np.float32), np.eye(2, dtype=np.float32), np.zeros(2, np.float32))
        s.add(st, [0, 1, 2, 3], [1.05, 0.95, 0.97, np.inf], 0)
        s.add(st, [0], [0.5], 0)
        p = s.target(0, 5, 0.02)
        self.assertAlmostEqual(p.sum(), 1.0, places=6)
        self.assertEqual(p[3], 0.0)
        self.assertEqual(p[4], 0.0)
        self.assertGreater(p[1], p[2])
        self.assertGreater(p[2], p[0])
        self.assertAlmostEqual(p[2] / p[1], np.exp(-0.02 / 0.02), places=5)
        np.testing.assert_array_equal(s.target(1, 5, 0.02), [1, 0, 0, 0, 0])
        self.assertAlmostEqual(s.regret(0, 2), 0.02, places=6)
        self.assertEqual(s.regret(0, 3), np.inf)
        self.assertIsNone(s.regret(0, 4))


class TinyRun(unittest.TestCase):
    def test_one_round_on_case14_exports_a_policy_onnx_runtime_agrees_with(self):
        """With the maintenance horizon (a sixth feature per frame), the lookahead expert and two
        validation repeats: the pieces a WCCI run uses."""
        import onnxruntime as ort

        from train.export import export_policy

        with tempfile.TemporaryDirectory() as d:
            args = argparse.Namespace(env=str(CASE14), out=f"{d}/run", rounds=1, windows=3, updates=3, beta=0.5, workers=2, threads=1, seed=0,
                                      margins=[0.0, 2.0], maintenance_horizon=12, lookahead=12, valid_repeats=2, config=json.dumps({"width": 8, "heads": 2, "enc_blocks": 1, "actor_blocks": 1, "batch": 8}),
                                      safe_rho=0.95, hazard_share=0.5)
            cloner = Cloner(args)
            best = cloner.run()
            # --safe-rho: where doing nothing's simulated max rho is below it, "keep" is the whole label
            for k, rho in zip(cloner.data.k, cloner.data.rho, strict=False):
                if len(k) > 1:
                    self.assertGreaterEqual(float(rho[0]), 0.95, "a searched state is one where doing nothing is not safe")
                else:
                    self.assertEqual(list(k), [0])
            log = pathlib.Path(f"{d}/run/clone_log.csv").read_text()
            self.assertIn("valid_score", log.splitlines()[0])
            policy, ck = load_policy(best)
            self.assertIn(ck["margin"], [0.0, 2.0])
            self.assertEqual(ck["meta"]["features"]["maintenance_horizon"], 12)
            self.assertEqual(ck["encoder"]["inp.weight"].shape[1], 6 * ck["meta"]["features"]["history"])
            row = next(csv.DictReader(io.StringIO(log)))
            self.assertEqual(len(row["valid_scores"].split()), 2 * len(split_of(CASE14)["valid"]), "each validation episode twice")
            self.resumes_where_it_stopped(args, d, ck)
            out = export_policy(policy, ck["meta"], str(CASE14), f"{d}/model", {"trainer": "test", "updates": 0, "env_steps": 0, "seed": 0, "notes": "{}"})
            parity = json.loads((out / "parity.json").read_text())
            sess = ort.InferenceSession(str(out / "policy.onnx"))
            n = len(parity["cases"][0]["topology"])
            for case in parity["cases"]:
                feeds = {"features": np.asarray(case["features"], np.float32).reshape(1, n, -1),
                         "adjacency": np.asarray(case["adjacency"], np.float32).reshape(1, n, n),
                         "topology": np.asarray(case["topology"], np.float32).reshape(1, n)}
                np.testing.assert_allclose(sess.run(None, feeds)[0][0], case["goal"], atol=1e-5)
                self.assertTrue(np.all(np.abs(np.abs(case["goal"]) - VALUE) < 1e-6), "goals are ±VALUE")

    def resumes_where_it_stopped(self, args, d, first):
        """--resume from last.pt: round 1 is played with round 0's network, table and states
        (samples.npz), and the log goes on."""
        last = torch.load(f"{d}/run/last.pt", weights_only=False)
        before = Samples.load(f"{d}/run/samples.npz")
        shutil.copy(f"{d}/run/last.pt", f"{d}/run/last0.pt")
        self.assertEqual(len(before), last["samples"])
        resumed = Cloner(argparse.Namespace(**(vars(args) | {"rounds": 2, "resume": f"{d}/run/last.pt", "config": None})))
        self.assertEqual(resumed.start_round, 1)
        self.assertEqual(resumed.meta, first["meta"], "the normalisation is the checkpoint's, not fitted again")
        np.testing.assert_array_equal(resumed.configs.table(), last["table"])
        for part, mine in (("encoder", resumed.encoder), ("head", resumed.head)):
            for name, w in last[part].items():
                torch.testing.assert_close(mine.state_dict()[name], w)
        self.assertEqual(len(resumed.data), len(before))
        for i in range(len(before)):
            for name in ("x", "a", "t", "k", "rho"):
                np.testing.assert_array_equal(getattr(resumed.data, name)[i], getattr(before, name)[i])
        self.assertEqual(resumed.data.round, before.round)
        resumed.run()
        rows = list(csv.DictReader(io.StringIO(pathlib.Path(f"{d}/run/clone_log.csv").read_text())))
        self.assertEqual([r["round"] for r in rows], ["0", "1"])
        self.assertGreater(int(rows[1]["samples"]), int(rows[0]["samples"]), "round 1 learns from round 0's states and its own")
        self.assertGreater(int(rows[1]["total_env_steps"]), int(rows[0]["total_env_steps"]))
        self.assertIn("resumes", json.loads(pathlib.Path(f"{d}/run/config.json").read_text()))
        # from round 0's checkpoint again (as from an earlier best.pt): round 1's states and row go
        again = Cloner(argparse.Namespace(**(vars(args) | {"rounds": 1, "resume": f"{d}/run/last0.pt", "config": None})))
        self.assertEqual(len(again.data), len(before), "the checkpoint's own states only")
        rows = list(csv.DictReader(io.StringIO(pathlib.Path(f"{d}/run/clone_log.csv").read_text())))
        self.assertEqual([r["round"] for r in rows], ["0"])


if __name__ == "__main__":
    unittest.main()
