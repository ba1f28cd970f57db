"""GridAgentClient: a grid2op BaseAgent whose act() posts obs.to_json() to a grid-agent
server and plays the action it answers (the server's dict goes through env.action_space).
With forecast=True it also sends the horizon-1 forecast (obs.get_forecasted_inj()), which the
server's search agents then simulate with, as Grid2Op's own obs.simulate does."""
import contextlib
import os

from grid2op.Agent import BaseAgent

from .http import Connection, ServerError


def forecast_json(observation):
    """The `forecast` field of POST /act: Grid2Op's horizon-1 forecast of the injections."""
    prod_p, prod_v, load_p, load_q = observation.get_forecasted_inj(1)
    return {"prod_p": [float(x) for x in prod_p], "prod_v": [float(x) for x in prod_v],
            "load_p": [float(x) for x in load_p], "load_q": [float(x) for x in load_q]}


class GridAgentClient(BaseAgent):
    """`timeout`: seconds per request; `retries`: how many times a 503 is retried (with
    back-off) before ServerError; one kept-alive connection for the whole episode."""

    def __init__(self, action_space, url="http://127.0.0.1:8080", model=None, timeout=30.0, forecast=False, api_key=None, retries=4):
        super().__init__(action_space)
        self.forecast = forecast
        # the server's --api-key-file key, if it has one (default: $GRIDAGENT_API_KEY)
        key = api_key if api_key is not None else os.environ.get("GRIDAGENT_API_KEY") or None
        self.http = Connection(url, timeout=timeout, retries=retries, api_key=key)
        self.model = model
        self.episode_id = None
        self.last_reason = None

    def _post(self, path, payload):
        return self.http.request("POST", path, payload)

    def _end_episode(self):
        if self.episode_id is not None:
            with contextlib.suppress(ServerError, OSError):  # expired or unreachable: nothing left to end
                self.http.request("DELETE", f"/episodes/{self.episode_id}")
            self.episode_id = None

    def reset(self, obs):
        """A new episode: the server keeps its history and pending goal under a new id."""
        self._end_episode()
        body = {"model": self.model} if self.model else {}
        self.episode_id = self._post("/episodes", body)["episode_id"]

    def act(self, observation, reward, done=False):
        if self.episode_id is None:
            self.reset(observation)
        payload = {"observation": observation.to_json(), "episode_id": self.episode_id}
        if self.model:
            payload["model"] = self.model
        if self.forecast:
            payload["forecast"] = forecast_json(observation)
        answer = self._post("/act", payload)
        self.last_reason = answer.get("reason")
        return self.action_space(answer["action"])

    def close(self):
        self._end_episode()
        self.http.close()
