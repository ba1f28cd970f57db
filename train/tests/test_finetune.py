"""SAC fine-tuning of an imitation policy (train/finetune.py): the candidates and goals the
critic is asked about, the served choice kept, what the warm-up protects, and a tiny run on
case14 from a one-round imitation checkpoint to a best.pt that exports.

    .venv/bin/python -m unittest train.tests.test_finetune
"""
import argparse
import csv
import json
import pathlib
import tempfile
import types
import unittest

import numpy as np
import torch

from train.clone import VALUE, Cloner, load_policy
from train.data import ROOT
from train.finetune import FinetuneTrainer, main

CASE14 = ROOT / "data" / "l2rpn_case14_sandbox"
TINY = {"width": 8, "heads": 2, "enc_blocks": 1, "actor_blocks": 1, "batch": 8}


def imitation_checkpoint(d):
    args = argparse.Namespace(env=str(CASE14), out=f"{d}/clone", rounds=1, windows=3, updates=3, beta=0.5, workers=1, threads=1, seed=0,
                              margins=[1.0], maintenance_horizon=0, lookahead=0, valid_repeats=1, config=json.dumps(TINY),
                              safe_rho=None, hazard_share=None)
    return Cloner(args).run()


def trainer_args(d, init, **over):
    return types.SimpleNamespace(**({"init": str(init), "env": str(CASE14), "out": f"{d}/sac", "updates": 6, "settings": ["thresholds.undo_rho=1.0"],
                                     "config": json.dumps({"batch": 4, "critic_warmup": 2, "actor_lr": 1e-2}), "workers": 1, "threads": 1,
                                     "valid_every": 3, "checkpoint_every": 3, "learn_start": 4, "seed": 0, "resume": False, "device": "cpu",
                                     "param": None, "reconnection": "any", "recovery_rho": None, "demo_prob": 0.0, "ray": None,
                                     "save_replay": False} | over))


class FineTune(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.TemporaryDirectory()
        cls.init = imitation_checkpoint(cls.dir.name)

    @classmethod
    def tearDownClass(cls):
        cls.dir.cleanup()

    def test_candidates_goals_and_the_served_choice(self):
        with tempfile.TemporaryDirectory() as d:
            t = FinetuneTrainer(trainer_args(d, self.init))
            self.assertEqual(t.meta["thresholds"]["undo_rho"], 1.0, "--set reaches the training simulator")
            agent = t.agent
            state = t.sim.reset(t.split["valid"][0]["scenario"], seed=0, start=0, max_steps=10, stress=1.0)
            from train.data import to_state
            s = to_state(state, t.n, t.f)
            x, a, topo = (torch.from_numpy(np.array(v)).float().unsqueeze(0) for v in s)
            logits = agent.offset_logits(agent.actor, x, a, topo)
            k = agent.candidates(logits)
            self.assertEqual(int(k[0, 0]), 0, "keep is always a candidate")
            m = min(agent.cfg["candidates"], logits.shape[1])
            self.assertEqual(k.shape[1], m)
            best = logits[0, 1:].topk(m - 1).indices + 1
            self.assertEqual(sorted(k[0, 1:].tolist()), sorted(best.tolist()))
            goals = agent.goals(k, topo)
            self.assertEqual(tuple(goals.shape), (1, m, t.g))
            self.assertTrue(torch.all((goals.abs() - VALUE).abs() < 1e-6))
            # keep's goal is the current topology of the goal entries
            current = torch.where(topo[0, agent.actor.nodes] > 0.5, VALUE, -VALUE)
            torch.testing.assert_close(goals[0, 0], current)
            # the deterministic goal is the imitation policy's (the margin rule), at the start
            np.testing.assert_allclose(agent.act(s, True), agent.reference(x, a, topo)[0].numpy())
            # a sampled goal is one of the candidates'
            for _ in range(5):
                g = torch.from_numpy(agent.act(s, False))
                self.assertTrue(any(torch.allclose(g, goals[0, j]) for j in range(m)))

    def test_the_actor_is_left_alone_during_the_critic_warm_up(self):
        with tempfile.TemporaryDirectory() as d:
            t = FinetuneTrainer(trainer_args(d, self.init, config=json.dumps({"batch": 4, "critic_warmup": 4, "actor_lr": 1e-2, "actor_delay": 1})))
            before = {k: v.clone() for k, v in t.agent.actor.state_dict().items()}
            q_before = {k: v.clone() for k, v in t.agent.q.state_dict().items()}
            t.args.learn_start = 10**9  # episodes store their transitions, nothing is learnt yet
            while len(t.replay) < 8:
                t.run_episode(t.sample_train_episode() | {"max_steps": 50}, deterministic=False, learn=True)
            self.assertEqual(t.agent.updates, 0)
            for _ in range(4):
                t.agent.update(t.replay)
            for k, v in t.agent.actor.state_dict().items():
                torch.testing.assert_close(v, before[k], msg=f"actor {k} moved during the warm-up")
            self.assertTrue(any(not torch.equal(v, q_before[k]) for k, v in t.agent.q.state_dict().items()), "the critic learns")
            info = t.agent.update(t.replay)
            self.assertIn("kl", info)
            self.assertTrue(any(not torch.equal(v, before[k]) for k, v in t.agent.actor.state_dict().items()), "then the actor moves")
            for k, v in t.agent.reference.state_dict().items():
                torch.testing.assert_close(v, before[k], msg="the KL reference stays the imitation policy")

    def test_a_tiny_run_validates_first_keeps_an_exportable_best_and_resumes(self):
        from train.export import export_policy

        with tempfile.TemporaryDirectory() as d:
            argv = ["--init", str(self.init), "--env", str(CASE14), "--out", f"{d}/sac", "--updates", "6", "--valid-every", "3",
                    "--checkpoint-every", "3", "--learn-start", "4", "--threads", "1", "--set", "thresholds.undo_rho=1.0",
                    "--config", json.dumps({"batch": 4, "critic_warmup": 2})]
            main(argv)
            rows = list(csv.DictReader(pathlib.Path(f"{d}/sac/valid_log.csv").read_text().splitlines()))
            self.assertEqual(rows[0]["update"], "0", "the imitation policy is validated before the first update")
            self.assertIn("3", [r["update"] for r in rows])
            policy, ck = load_policy(f"{d}/sac/best.pt")
            init = torch.load(self.init, weights_only=False)
            self.assertEqual(ck["meta"], init["meta"], "best.pt keeps the imitation's normalisation; serving settings come at export")
            self.assertEqual(ck["finetune"]["settings"], ["thresholds.undo_rho=1.0"])
            np.testing.assert_array_equal(ck["table"], init["table"])
            out = export_policy(policy, ck["meta"], str(CASE14), f"{d}/model", {"trainer": "test", "updates": 0, "env_steps": 0, "seed": 0, "notes": "{}"})
            self.assertTrue((out / "policy.onnx").exists())
            main(argv[:6] + ["--updates", "9"] + argv[8:-2] + ["--config", json.dumps({"actor_lr": 0.5, "kl_weight": 0.1}), "--resume"])
            ck2 = torch.load(f"{d}/sac/checkpoint.pt", weights_only=False)
            self.assertEqual(ck2["agent"]["updates"], 9, "resumed at 6, went on to 9")
            self.assertEqual((ck2["cfg"]["actor_lr"], ck2["cfg"]["kl_weight"], ck2["cfg"]["batch"]), (0.5, 0.1, 4), "new settings on resume, the rest kept")
            self.assertEqual(ck2["agent"]["opt_actor"]["param_groups"][0]["lr"], 0.5, "the optimiser's rate too")
            rows = list(csv.DictReader(pathlib.Path(f"{d}/sac/valid_log.csv").read_text().splitlines()))
            self.assertEqual([r["update"] for r in rows].count("0"), 1, "no second validation of the start on resume")


if __name__ == "__main__":
    unittest.main()
