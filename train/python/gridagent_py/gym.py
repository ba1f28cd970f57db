"""A `gymnasium.Env` over gridagent's simulator, with the conventions of Grid2Op's `gym_compat`.

    import gymnasium, gridagent_py
    env = gymnasium.make("gridagent/GridEnv-v0", env_dir="data/rte_case5_example")
    obs, info = env.reset(seed=0, options={"time serie id": 0})
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Observations: a float32 Box over `obs_attr_to_keep` (Grid2Op's attribute names, concatenated in their
sorted order, as `BoxGymObsSpace` does), or a Dict of Boxes with `obs_type="dict"`. Actions: `act_type="discrete"`
picks one of `actions` (Grid2Op action dicts, or a JSON file: a list of them, or a model folder's
`actions.json`; by default do-nothing and each line's disconnection and reconnection), as
`DiscreteActSpace`; `act_type="multidiscrete"` sets every element's bus, four choices each as
`MultiDiscreteActSpace`'s "set_bus" (0: disconnect, 1: no change, 2: bus 1, 3: bus 2).

`reset(seed=k)` seeds as `grid2op.gym_compat.GymEnv.reset(seed=k)` does: gymnasium's generator,
then two draws for the spaces and a third that seeds the Grid2Op environment, so the same seed and
`{"time serie id": i}` give the same maintenance and the same episode as Grid2Op. Options: "time serie
id" (index or name), "init ts" (first step), "max step" (a step limit: `truncated` when reached).
`terminated` is a game over, `truncated` the end of the scenario or the step limit.
"""

import json
from pathlib import Path

import gymnasium
import numpy as np
from gymnasium import spaces

from ._native import Env

# Grid2Op's dt_int: the seeds GymEnv draws are below its maximum
_MAX_SEED = np.iinfo(np.int32).max
# (low, high) of each attribute a Box may keep: finite, the bounds the server's observation checks
# use (grid/src/observation/validate.rs); every other attribute is within +-1e6 (MW, MVAr, degrees)
_BIG = 1e6
_BOUNDS = {
    "rho": (0.0, 1e4),
    "line_status": (0.0, 1.0),
    "topo_vect": (-1.0, 2.0),
    "a_or": (0.0, 1e7),
    "a_ex": (0.0, 1e7),
    "thermal_limit": (0.0, 1e7),
    "v_or": (0.0, 1e4),
    "v_ex": (0.0, 1e4),
    "load_v": (0.0, 1e4),
    "gen_v": (0.0, 1e4),
    "theta_or": (-360.0, 360.0),
    "theta_ex": (-360.0, 360.0),
    "load_theta": (-360.0, 360.0),
    "gen_theta": (-360.0, 360.0),
    "timestep_overflow": (0.0, _BIG),
    "time_before_cooldown_line": (0.0, _BIG),
    "time_before_cooldown_sub": (0.0, _BIG),
    "time_next_maintenance": (-1.0, _BIG),
    "duration_next_maintenance": (0.0, _BIG),
    "month": (1.0, 12.0),
    "day": (1.0, 31.0),
    "hour_of_day": (0.0, 23.0),
    "minute_of_hour": (0.0, 59.0),
    "day_of_week": (0.0, 6.0),
    "current_step": (0.0, _BIG),
    "max_step": (0.0, _BIG),
}
REWARDS = ("l2rpn", "l2rpn2020", "smaac")


def _sample_seed(np_random):
    # grid2op.gym_compat.utils.sample_seed
    return int(np_random.integers(0, _MAX_SEED))


def default_actions(n_line):
    """Do-nothing, then each line's disconnection and reconnection."""
    acts = [{}]
    for line in range(n_line):
        acts.append({"set_line_status": [[line, -1]]})
        acts.append({"set_line_status": [[line, 1]]})
    return acts


def read_actions(source):
    """Grid2Op action dicts from a list, a JSON file holding one, or a model folder's actions.json."""
    if not isinstance(source, (str, Path)):
        return list(source)
    path = Path(source)
    if path.is_dir():
        path = path / "actions.json"
    doc = json.loads(path.read_text())
    if isinstance(doc, dict) and doc.get("format", "").startswith("gridagent-actions/"):
        return [{}] + [{"set_bus": {"substations_id": [[a["sub"], a["buses"]]]}} for a in doc["actions"]]
    if not isinstance(doc, list):
        raise ValueError(f"{path}: expected a list of Grid2Op action dicts or a gridagent actions.json")
    return doc


class GridEnv(gymnasium.Env):
    """Grid2Op 1.12's rules on a Grid2Op environment folder, at the speed of the Rust simulator."""

    metadata = {"render_modes": []}

    def __init__(self, env_dir, obs_attr_to_keep=("rho", "line_status", "topo_vect"), obs_type="box", act_type="discrete",
                 actions=None, reward="l2rpn", params=None):
        if obs_type not in ("box", "dict"):
            raise ValueError(f"obs_type {obs_type!r}: expected 'box' or 'dict'")
        if act_type not in ("discrete", "multidiscrete"):
            raise ValueError(f"act_type {act_type!r}: expected 'discrete' or 'multidiscrete'")
        if reward not in REWARDS:
            raise ValueError(f"reward {reward!r}: expected one of {REWARDS}")
        self.env_dir = str(env_dir)
        self._env = Env(self.env_dir, params)
        self.scenarios = self._env.scenarios()
        self.layout = json.loads(self._env.layout_json())
        self.reward_kind = reward
        self.obs_type = obs_type
        # sorted, as BoxGymObsSpace concatenates them
        self.obs_attr_to_keep = tuple(sorted(obs_attr_to_keep))
        # the sizes of each attribute, read off a first observation by the vector the env will read
        self._env.reset(self.scenarios[0], seed=0)
        self._sizes, unknown = {}, []
        for a in self.obs_attr_to_keep:
            try:
                self._sizes[a] = len(self._env.observation_vector([a])) // np.dtype(np.float32).itemsize
            except ValueError:
                unknown.append(a)
        if unknown:
            names = sorted(json.loads(self._env.observation_json()))
            raise ValueError(f"obs_attr_to_keep: unknown attributes {unknown} (Grid2Op's names: {names})")
        self._names = list(self.obs_attr_to_keep)
        ends = np.cumsum([self._sizes[a] for a in self._names])
        self._slices = {a: slice(int(e - self._sizes[a]), int(e)) for a, e in zip(self._names, ends, strict=True)}
        boxes = {a: self._box(a, n) for a, n in self._sizes.items()}
        if obs_type == "dict":
            self.observation_space = spaces.Dict(boxes)
        else:
            self.observation_space = spaces.Box(np.concatenate([b.low for b in boxes.values()]),
                                                np.concatenate([b.high for b in boxes.values()]), dtype=np.float32)
        self.dim_topo = self._env.dim_topo
        if act_type == "discrete":
            self.actions = read_actions(actions) if actions is not None else default_actions(len(self.layout["line_or_pos_topo_vect"]))
            self._action_json = [json.dumps(a) for a in self.actions]
            self.action_space = spaces.Discrete(len(self.actions))
        else:
            self.actions = None
            self.action_space = spaces.MultiDiscrete(np.full(self.dim_topo, 4))
        self._max_step = None
        self._steps = 0

    @staticmethod
    def _box(attr, n):
        low, high = _BOUNDS.get(attr, (-_BIG, _BIG))
        return spaces.Box(np.full(n, low, dtype=np.float32), np.full(n, high, dtype=np.float32), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        options = dict(options or {})
        if seed is not None:
            # as GymEnv: the action and observation spaces' seeds, then the Grid2Op env's
            self.action_space.seed(_sample_seed(self.np_random))
            self.observation_space.seed(_sample_seed(self.np_random))
        env_seed = _sample_seed(self.np_random)
        ts = options.get("time serie id")
        if ts is None:
            scenario = self.scenarios[int(self.np_random.integers(len(self.scenarios)))]
        elif isinstance(ts, str):
            scenario = ts
        else:
            scenario = self.scenarios[int(ts)]
        init_ts = int(options.get("init ts", 0))
        self._max_step = options.get("max step")
        self._env.reset(scenario, seed=env_seed, start=init_ts, max_steps=None)
        self._steps = 0
        return self._observation(), {"time serie id": scenario, "seed": seed, "grid2op_env_seed": env_seed}

    def step(self, action):
        if self.actions is not None:
            action_json = self._action_json[int(action)]
        else:
            buses = np.asarray(action, dtype=np.int64) - 1  # 0 -> -1 (disconnect), 1 -> 0 (no change), 2, 3 -> bus 1, 2
            action_json = json.dumps({"set_bus": buses.tolist()} if buses.any() else {})
        loss_reward, cost, done, info = self._env.step(action_json)
        info = json.loads(info)
        self._steps += 1
        game_over = info.pop("game_over", None) or {}
        terminated = bool(done and game_over.get("kind") != "end_of_data")
        truncated = bool(done and not terminated) or (self._max_step is not None and self._steps >= int(self._max_step))
        for key in ("is_illegal", "is_ambiguous"):
            info.setdefault(key, False)
        info["is_dispatching_illegal"] = bool(info.pop("failed_redispatching", False))
        # Grid2Op's info names a game over's cause under "exception"
        info["exception"] = [f"{game_over['kind']}: {game_over.get('detail', '')}".rstrip(": ")] if terminated else []
        flat = self._flat()
        return self._observation(flat), self._reward(terminated, loss_reward, cost, flat), terminated, truncated, info

    def _flat(self):
        return np.frombuffer(self._env.observation_vector(self._names), dtype=np.float32)

    def _observation(self, flat=None):
        if flat is None:
            flat = self._flat()
        if self.obs_type == "box":
            return flat.copy()
        return {a: flat[self._slices[a]].copy() for a in self.obs_attr_to_keep}

    def _reward(self, terminated, loss_reward, cost, flat):
        if self.reward_kind == "smaac":
            return float(loss_reward)
        if self.reward_kind == "l2rpn2020":
            return -float(cost)
        # Grid2Op's L2RPNReward: the lines' spare capacity, sum(max(1 - rho^2, 0)); 0 on a game over
        if terminated:
            return 0.0
        # the observation's own rho when it keeps it, else read for the reward alone
        if "rho" in self._slices:
            rho = flat[self._slices["rho"]].astype(np.float64)
        else:
            rho = np.frombuffer(self._env.observation_vector(["rho"]), dtype=np.float32).astype(np.float64)
        return float(np.maximum(1.0 - rho**2, 0.0).sum())
