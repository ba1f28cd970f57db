#!/usr/bin/env python3
"""Grid2Op's own ScoreL2RPN2020 on l2rpn_wcci_2020 Scenario_april_000 with `env_seeds=[k]`
(`agent_seeds=[k]`) for a few seeds, the random maintenance drawn by the seed (no frozen file),
for grid/tests/seeds.rs: do-nothing and Grid2Op's RecoPowerlineAgent, their scores and steps, to
compare with `grid-eval --seed k`'s in-process score.

    .venv/bin/python tools/reference/score_seeds.py     # writes grid/tests/fixtures/score_seeds.json.bz2
"""
import os
import shutil
import tempfile

import grid2op
from _common import DATA, provenance, write_fixture
from grid2op.Agent import DoNothingAgent, RecoPowerlineAgent
from grid2op.utils import ScoreL2RPN2020
from lightsim2grid import LightSimBackend

SEEDS = [0, 6, 11]


def main():
    tmp = tempfile.mkdtemp()
    out = {"provenance": provenance("score_seeds.py"), "env": "l2rpn_wcci_2020", "scenario": "Scenario_april_000", "runs": []}
    try:
        # ScoreL2RPN2020 writes its reference statistics into the env folder: a copy
        shutil.copytree(DATA / "l2rpn_wcci_2020", os.path.join(tmp, "l2rpn_wcci_2020"))
        env = grid2op.make(os.path.join(tmp, "l2rpn_wcci_2020"), backend=LightSimBackend())
        env.set_id(0)
        for k in SEEDS:
            sc = ScoreL2RPN2020(env, nb_scenario=1, env_seeds=[k], agent_seeds=[k])
            reco, reco_steps, total = sc.get(RecoPowerlineAgent(env.action_space))
            dn, dn_steps, _ = sc.get(DoNothingAgent(env.action_space))
            out["runs"].append({"seed": k, "total_steps": int(total[0]),
                                "do_nothing": {"score": float(dn[0]), "steps_played": int(dn_steps[0])},
                                "reconnect": {"score": float(reco[0]), "steps_played": int(reco_steps[0])}})
            print(f"seed {k}: reconnect {reco[0]:.6f} ({reco_steps[0]}), do-nothing {dn[0]:.6f} ({dn_steps[0]}) of {total[0]}", flush=True)
            sc.clear_all()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    write_fixture("score_seeds.json.bz2", out)


if __name__ == "__main__":
    main()
