"""A Gymnasium-style wrapper of the Rust simulator (no gymnasium dependency: same method
names and return values).

    from train.gym_env import GridEnv
    env = GridEnv("data/l2rpn_case14_sandbox")
    obs, info = env.reset(seed=0, options={"scenario": "0000", "stress": 1.1})
    obs, reward, terminated, truncated, info = env.step({})            # do nothing
    sim_obs, sim_reward, sim_done, sim_info = env.simulate({"set_bus": {...}})

Observations are dicts of numpy arrays with Grid2Op's names (`rho`, `topo_vect`, `p_or`, ...),
actions are Grid2Op action dicts (`act.as_serializable_dict()`). `env.features` is the agent
crate's feature extraction (the exact tensors the Rust SMAAC agent feeds its policy).
"""
import json

import gridagent_py
import numpy as np


def observation_arrays(obs_json):
    """Grid2Op's `obs.to_json()` text -> dict of numpy arrays (scalars stay scalars)."""
    out = {}
    for k, v in json.loads(obs_json).items():
        if isinstance(v, list):
            a = np.asarray(v)
            out[k] = a.astype(np.int32) if a.dtype.kind == "i" else a
        else:
            out[k] = v
    return out


class GridEnv:
    """reset / step / simulate with Grid2Op 1.12 rules on a Grid2Op environment folder."""

    metadata = {"render_modes": []}

    def __init__(self, env_dir, params=None, meta_json=None):
        self.env_dir = str(env_dir)
        self._env = gridagent_py.Env(self.env_dir, params)
        self.scenarios = self._env.scenarios()
        self.dim_topo = self._env.dim_topo
        self.features = gridagent_py.FeatureExtractor(self.env_dir, meta_json) if meta_json else None
        self._rng = np.random.default_rng()

    def reset(self, seed=None, options=None):
        """options: scenario (name; default random), start (row), max_steps, stress (scales
        loads and productions), maintenance_seed (random maintenance draw; default `seed`)."""
        o = dict(options or {})
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        scenario = o.get("scenario") or self.scenarios[int(self._rng.integers(len(self.scenarios)))]
        self._env.reset(scenario, seed=int(o.get("maintenance_seed", seed or 0)), start=int(o.get("start", 0)),
                        max_steps=o.get("max_steps"), stress=float(o.get("stress", 1.0)))
        if self.features is not None:
            self.features.reset()
        obs = self._observation()
        return obs, {"scenario": scenario, "max_steps": self._env.max_steps()}

    def step(self, action):
        """Returns (obs, reward, terminated, truncated, info): terminated on a game over,
        truncated at the end of the episode's data."""
        reward, cost, done, info = self._env.step(self._action_json(action))
        info = json.loads(info)
        info["score_cost"] = cost
        game_over = info.get("game_over") or {}
        failed = done and game_over.get("kind") != "end_of_data"
        return self._observation(), reward, failed, done and not failed, info

    def simulate(self, action):
        """Grid2Op's `obs.simulate(action)`: one step ahead on the forecasts; changes nothing."""
        obs, reward, cost, done, info = self._env.simulate(self._action_json(action))
        info = json.loads(info)
        info["score_cost"] = cost
        return observation_arrays(obs), reward, done, info

    def observation_json(self):
        return self._env.observation_json()

    def _observation(self):
        obs_json = self._env.observation_json()
        obs = observation_arrays(obs_json)
        if self.features is not None:
            x, a, t = self.features.observe(self._env)
            n, f = self.features.shapes
            obs["smaac"] = {"features": np.frombuffer(x, np.float32).reshape(n, f),
                            "adjacency": np.frombuffer(a, np.float32).reshape(n, n),
                            "topology": np.frombuffer(t, np.float32)}
        return obs

    @staticmethod
    def _action_json(action):
        if action is None:
            return "{}"
        return action if isinstance(action, str) else json.dumps(action)

    def close(self):
        pass
