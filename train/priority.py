"""Training windows sampled with priority to those the current policy loses early (as the
official SMAAC code samples chronics by how early the agent fails).

A window is a (scenario, start) pair of the split's training entry. Its priority is 1 until it
has been played, then the fraction of its steps the last episode on it did not survive, kept
above `floor` so that windows the policy finishes still come back now and then. A window is
drawn uniformly with probability `uniform`, else in proportion to its priority."""
import numpy as np


class WindowPriority:
    def __init__(self, scenarios, starts, floor=0.05, uniform=0.2):
        self.windows = [(sc, int(st)) for sc in scenarios for st in starts]
        self.index = {w: k for k, w in enumerate(self.windows)}
        self.priority = np.ones(len(self.windows))
        self.floor, self.uniform = float(floor), float(uniform)

    def sample(self, rng):
        """(scenario, start) of the next training episode."""
        if rng.random() < self.uniform:
            k = rng.integers(len(self.windows))
        else:
            k = rng.choice(len(self.windows), p=self.priority / self.priority.sum())
        return self.windows[k]

    def record(self, scenario, start, played, max_steps):
        """An episode on this window survived `played` of its `max_steps` steps."""
        lost = 1.0 - played / max(max_steps, 1)
        self.priority[self.index[(scenario, int(start))]] = max(lost, self.floor)

    def state_dict(self):
        return {"windows": self.windows, "priority": self.priority.tolist()}

    def load_state_dict(self, st):
        for w, p in zip(st["windows"], st["priority"], strict=False):
            k = self.index.get((w[0], int(w[1])))
            if k is not None:
                self.priority[k] = p

    def summary(self):
        """Mean priority and the share of windows never played (for the log)."""
        return float(self.priority.mean()), float(np.mean(self.priority == 1.0))
