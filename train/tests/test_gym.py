"""gridagent_py.gym against gymnasium's checker, Grid2Op's own gym_compat.GymEnv (same seed, same
actions: the same observations and the same last step), and Stable-Baselines3's PPO."""

import json
import os
import tempfile
import unittest
import warnings

import gridagent_py
import gymnasium
import numpy as np
from gridagent_py.gym import GridEnv, default_actions, read_actions  # the package registers gridagent/GridEnv-v0
from gymnasium.utils.env_checker import check_env

from train.data import ROOT

CASE5 = str(ROOT / "data" / "rte_case5_example")
WCCI = str(ROOT / "data" / "l2rpn_wcci_2020")
ATTRS = ["rho", "line_status", "topo_vect", "p_or", "time_before_cooldown_line"]


def grid2op_gym(env_dir, actions):
    import grid2op
    from grid2op.gym_compat import BoxGymObsSpace, DiscreteActSpace, GymEnv
    from lightsim2grid import LightSimBackend

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        g = grid2op.make(env_dir, backend=LightSimBackend())
    env = GymEnv(g)
    env.observation_space = BoxGymObsSpace(g.observation_space, attr_to_keep=ATTRS)
    env.action_space = DiscreteActSpace(g.action_space, action_list=[g.action_space(a) for a in actions])
    return env


class Checker(unittest.TestCase):
    def test_the_registered_env_passes_gymnasiums_checker_without_warnings(self):
        for kwargs in ({}, {"obs_type": "dict", "act_type": "multidiscrete", "obs_attr_to_keep": ATTRS}):
            env = gymnasium.make("gridagent/GridEnv-v0", env_dir=CASE5, **kwargs)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                check_env(env.unwrapped)
            self.assertEqual([str(w.message) for w in caught], [], kwargs)

    def test_bad_arguments_are_refused_by_name(self):
        for kwargs, needle in (({"obs_attr_to_keep": ["rho", "nope"]}, "nope"), ({"act_type": "box"}, "act_type"),
                               ({"reward": "money"}, "reward")):
            with self.assertRaisesRegex(ValueError, needle):
                GridEnv(CASE5, **kwargs)

    def test_a_model_folders_table_is_a_discrete_action_list(self):
        acts = read_actions(ROOT / "models" / "l2rpn_wcci_2020")
        self.assertEqual(acts[0], {})
        self.assertIn("substations_id", acts[1]["set_bus"])
        env = GridEnv(WCCI, actions=acts)
        env.reset(seed=1, options={"time serie id": 0})
        _, _, terminated, _, info = env.step(1)
        self.assertFalse(info["is_illegal"] or info["is_ambiguous"], info)


class ObservationVector(unittest.TestCase):
    def test_every_attribute_is_its_grid2op_json_value(self):
        env = gridagent_py.Env(WCCI)
        env.reset(env.scenarios()[0], seed=0)
        for _ in range(3):
            env.step("{}")
        doc = json.loads(env.observation_json())
        names = [k for k, v in doc.items() if isinstance(v, (int, float)) or (isinstance(v, list) and v and isinstance(v[0], (int, float)))]
        self.assertGreater(len(names), 30)
        for name in names:
            got = np.frombuffer(env.observation_vector([name]), dtype=np.float32)
            np.testing.assert_allclose(got, np.asarray(doc[name], dtype=np.float32).reshape(-1), rtol=1e-6, err_msg=name)
        with self.assertRaisesRegex(ValueError, "no attribute `nope`"):
            env.observation_vector(["rho", "nope"])
        # Grid2Op's gym name for the limits, as BoxGymObsSpace takes it
        limits = np.frombuffer(env.observation_vector(["thermal_limit"]), dtype=np.float32)
        np.testing.assert_allclose(limits, np.asarray(doc["_thermal_limit"], dtype=np.float32))
        gym_env = GridEnv(WCCI, obs_attr_to_keep=("rho", "thermal_limit"))
        obs, _ = gym_env.reset(seed=0)
        self.assertTrue(gym_env.observation_space.contains(obs))


class SameAsGrid2Op(unittest.TestCase):
    """The same seed, scenario and actions in Grid2Op's GymEnv and here."""

    def play_both(self, env_dir, steps, act_prob):
        ours = GridEnv(env_dir, obs_attr_to_keep=ATTRS)
        actions = default_actions(len(ours.layout["line_or_pos_topo_vect"]))
        theirs = grid2op_gym(env_dir, actions)
        o1, i1 = ours.reset(seed=3, options={"time serie id": 0})
        o2, i2 = theirs.reset(seed=3, options={"time serie id": 0})
        self.assertEqual(i1["grid2op_env_seed"], i2["grid2op_env_seed"], "the Grid2Op env is seeded with the same draw")
        np.testing.assert_allclose(o1, o2, rtol=1e-5, atol=1e-4)
        rng = np.random.default_rng(0)
        self.acted = 0
        for t in range(steps):
            a = int(rng.integers(1, len(actions))) if rng.random() < act_prob else 0
            self.acted += a != 0
            o1, _, term1, trunc1, info1 = ours.step(a)
            o2, _, term2, trunc2, info2 = theirs.step(a)
            self.assertEqual((term1, info1["is_illegal"]), (term2, bool(info2["is_illegal"])), f"step {t}, action {actions[a]}")
            if term1:
                return t
            np.testing.assert_allclose(o1, o2, rtol=1e-5, atol=1e-3, err_msg=f"step {t}, action {actions[a]}")
        return steps

    def test_case5(self):
        self.play_both(CASE5, 300, 0.05)
        self.assertGreater(self.acted, 0, "line actions were played, not only do-nothing")

    def test_wcci(self):
        self.play_both(WCCI, 150, 0.02)
        self.assertGreater(self.acted, 0, "line actions were played, not only do-nothing")


class StableBaselines3(unittest.TestCase):
    def test_ppo_trains_saves_loads_and_acts(self):
        from stable_baselines3 import PPO

        env = gymnasium.make("gridagent/GridEnv-v0", env_dir=CASE5)
        model = PPO("MlpPolicy", env, n_steps=256, batch_size=64, n_epochs=2, seed=0, device="cpu", verbose=0)
        model.learn(total_timesteps=2048)
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "ppo_case5")
            model.save(path)
            loaded = PPO.load(path, device="cpu")
        obs, _ = env.reset(seed=0)
        for _ in range(20):
            action, _ = loaded.predict(obs, deterministic=True)
            self.assertTrue(env.action_space.contains(int(action)))
            obs, _, terminated, truncated, _ = env.step(int(action))
            if terminated or truncated:
                obs, _ = env.reset()


class Vector(unittest.TestCase):
    def test_two_simulators_in_subprocesses(self):
        envs = gymnasium.vector.AsyncVectorEnv([lambda: GridEnv(CASE5)] * 2)
        try:
            obs, _ = envs.reset(seed=[0, 1])
            self.assertEqual(obs.shape[0], 2)
            obs, rewards, terminated, truncated, _ = envs.step(np.array([0, 0]))
            self.assertEqual(rewards.shape, (2,))
        finally:
            envs.close()


class RLlib(unittest.TestCase):
    def test_ppo_iterates_on_a_local_ray_cluster_and_its_checkpoint_acts(self):
        import subprocess
        import sys

        with tempfile.TemporaryDirectory() as d:
            report = os.path.join(d, "report.json")
            run = subprocess.run([sys.executable, "-m", "train.rllib_ppo", "--env", str(CASE5), "--iterations", "2",
                                  "--batch", "128", "--env-runners", "1", "--out", report],
                                 cwd=ROOT, capture_output=True, text=True, timeout=1200)
            self.assertEqual(run.returncode, 0, run.stderr[-3000:])
            with open(report) as f:
                doc = json.load(f)
            self.assertTrue(os.path.isdir(doc["checkpoint"]))
        self.assertEqual([it["env_steps_sampled"] for it in doc["iterations"]], [128, 256])
        self.assertGreater(doc["iterations"][-1]["episodes"], 0)
        n = GridEnv(CASE5).action_space.n
        self.assertTrue(doc["restored_actions"], "the restored policy played")
        self.assertTrue(all(0 <= a < n for a in doc["restored_actions"]))


if __name__ == "__main__":
    unittest.main()
