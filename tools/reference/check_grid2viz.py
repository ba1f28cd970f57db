#!/usr/bin/env python3
"""grid2viz's own episode analytics on a `grid-eval --episode-logs` folder.

    python tools/reference/check_grid2viz.py <logs folder> <episode name> <agent> [<folder with grid2viz and plotly>]

grid2viz builds every view of its app from `grid2viz.src.kpi.EpisodeAnalytics` (the data frames of
loads, productions, rho, actions, maintenance, overflows, rewards); this computes them from the
folder and checks their sizes against the episode. Prints one JSON line; exit code 1 on a
mismatch. (The Dash app itself is not started.)
"""
import json
import sys
import warnings

warnings.filterwarnings("ignore")
if len(sys.argv) > 4:
    # after this Python's own packages: grid2viz's pins (numpy < 2, ...) are not installed with it
    sys.path.append(sys.argv[4])

from grid2op.Episode import EpisodeData  # noqa: E402
from grid2viz.src.kpi.EpisodeAnalytics import EpisodeAnalytics  # noqa: E402


def main():
    logs, name, agent = sys.argv[1:4]
    ep = EpisodeData.from_disk(logs, name)
    steps = int(ep.meta["nb_timestep_played"])
    a = EpisodeAnalytics(ep, name, agent)
    n_line = len(ep.observations[0].rho)
    checks = {"timesteps": (len(a.timesteps), steps), "action rows": (len(a.action_data_table), steps),
              "rho rows": (len(a.rho), steps * n_line), "overflow rows": (len(a.total_overflow_ts), steps)}
    bad = {k: v for k, v in checks.items() if v[0] != v[1]}
    if bad:
        print(f"grid2viz's analytics disagree with the episode: {bad}")
        return 1
    acted = int((a.action_data_table["action_subs"] > 0).sum() + (a.action_data_table["action_line"] > 0).sum())
    print(json.dumps({"episode": name, "steps": steps, "actions_seen_by_grid2viz": acted, "maintenance_rows": len(a.maintenances)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
