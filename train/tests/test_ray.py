"""Scale-out on Ray, on a local cluster (`ray.init(num_cpus=2)`): the evaluation gives
`grid-eval --jobs 1`'s numbers, and the trainer's rollouts run on Ray actors.

    .venv/bin/python -m unittest train.tests.test_ray
"""
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import unittest

from train.data import ROOT

CASE5 = ROOT / "data" / "rte_case5_example"
# what differs between two runs of the same episodes: timings and where they ran
TIMINGS = {"wall_s", "env_step_s", "agent_s", "mode"}


def grid_eval_binary():
    """The grid-eval that `cargo test` (CI) or a release build left, newest first."""
    if os.environ.get("GRIDAGENT_GRID_EVAL"):
        return os.environ["GRIDAGENT_GRID_EVAL"]
    found = [p for p in (ROOT / "target/debug/grid-eval", ROOT / "target/release/grid-eval") if p.is_file()]
    if not found:
        raise unittest.SkipTest("no grid-eval binary: cargo build -p grid-eval (scripts/test.sh builds it before these tests)")
    return str(max(found, key=lambda p: p.stat().st_mtime))


def without_timings(doc):
    if isinstance(doc, dict):
        return {k: without_timings(v) for k, v in doc.items() if k not in TIMINGS}
    if isinstance(doc, list):
        return [without_timings(v) for v in doc]
    return doc


class RayEvaluation(unittest.TestCase):
    def test_same_report_as_grid_eval_jobs_1(self):
        with tempfile.TemporaryDirectory() as d:
            cache = os.path.join(d, "cache")
            common = ["--env", str(CASE5), "--episodes", "4", "--max-steps", "300"]
            ours, theirs = os.path.join(d, "ray.json"), os.path.join(d, "grid-eval.json")
            env = dict(os.environ, GRIDAGENT_CACHE=cache, PYTHONPATH=str(ROOT))
            run = subprocess.run([sys.executable, "-m", "train.ray_eval", "--address", "local", "--num-cpus", "2", "--agents", "greedy,smaac,reconnect",
                                  "--report", ours, *common], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
            self.assertEqual(run.returncode, 0, run.stdout + run.stderr)
            self.assertIn("greedy", run.stdout)
            ge = subprocess.run([grid_eval_binary(), *common, "--jobs", "1", "--quiet", "--report", theirs, "compare", "--agents", "greedy,smaac,reconnect"],
                                cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
            self.assertEqual(ge.returncode, 0, ge.stderr)
            a, b = (json.loads(pathlib.Path(p).read_text()) for p in (ours, theirs))
            self.assertEqual([r["agent"] for r in a["agents"]], ["greedy", "smaac", "reconnect"])
            self.assertTrue(all("Ray" in r["mode"] for r in a["agents"]), [r["mode"] for r in a["agents"]])
            # the same episodes, scores, steps, actions and game overs, to the last digit
            self.assertEqual(without_timings(a), without_timings(b))
            self.assertEqual(sum(len(r["episodes"]) for r in a["agents"]), 12)

    def test_a_bad_split_is_a_clear_error(self):
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        run = subprocess.run([sys.executable, "-m", "train.ray_eval", "--address", "local", "--env", str(CASE5), "--agents", "greedy", "--split", "nonsense"],
                             cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
        self.assertNotEqual(run.returncode, 0)
        self.assertIn("nonsense", run.stderr)


class RayRollouts(unittest.TestCase):
    def test_trainer_rollouts_on_ray_actors(self):
        with tempfile.TemporaryDirectory() as d:
            env = dict(os.environ, PYTHONPATH=str(ROOT))
            run = subprocess.run([sys.executable, "-m", "train", "--env", str(CASE5), "--updates", "40", "--learn-start", "32", "--valid-every", "1000",
                                  "--checkpoint-every", "1000", "--out", os.path.join(d, "run"), "--no-export", "--threads", "1", "--workers", "2",
                                  "--ray", "local", "--config", json.dumps({"width": 16, "heads": 2, "enc_blocks": 1, "actor_blocks": 1, "batch": 16})],
                                 cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
            self.assertEqual(run.returncode, 0, run.stdout[-3000:] + run.stderr[-3000:])
            self.assertIn("2 rollout workers as Ray actors", run.stdout)
            counters = json.loads((pathlib.Path(d) / "run" / "counters.json").read_text())
            self.assertGreater(counters["env_steps"], 0)
            self.assertGreater(counters["episodes"], 0)
            rows = (pathlib.Path(d) / "run" / "train_log.csv").read_text().splitlines()
            self.assertEqual(len(rows) - 1, counters["episodes"], "one log row per episode")


if __name__ == "__main__":
    unittest.main()
