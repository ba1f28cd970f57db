"""The consistent demonstrator (beyond the paper): one goal for every training window.

The per-state demonstrator (`SmaacSim.demonstrator_goal`) picks a different split on different
windows, and a small network averages those into goals that split several substations at
once. This one chooses a single goal before training starts:

1. candidates: every safe change cheaper than doing nothing (`SmaacSim.change_candidates`)
   at the first state of any training window (each start x stress, maintenance seed 0);
2. each candidate is played as the goal of every decision of every such window (the agent's
   rules around it: reconnection, CAPA, hazard decisions answered with the same goal), and
   scored with the L2RPN 2020 score against the same do-nothing references as validation;
3. the candidate with the best mean score wins if it beats the goal of the start topology
   (the reconnection rule alone); otherwise there is no demonstration.

Only training windows are played; validation and test windows are never read here.
"""
import gridagent_py
import numpy as np


def training_windows(split):
    tr = split["train"]
    return [dict(scenario=sc, start=int(st), max_steps=int(tr["max_steps"]), stress=float(s), seed=0)
            for sc in tr["scenarios"] for st in tr["starts"] for s in tr["stress"]]


def play_fixed_goal(sim, window, goal, reference):
    """The L2RPN 2020 score of `window` when every decision gets `goal`."""
    sim.reset(window["scenario"], seed=window["seed"], start=window["start"], max_steps=window["max_steps"], stress=window["stress"])
    goal = [float(v) for v in goal]
    while not sim.advance(goal)[2]:
        pass
    return gridagent_py.l2rpn_score(reference(window), sim.episode_costs_json())


def consistent_goal(sim, split, reference, safe_rho=0.9, value=0.8, log=print):
    """Returns (goal or None, report): the report has the rule-alone and the winner's mean
    training score and the number of candidates played."""
    windows = training_windows(split)
    candidates = {}
    start_goal = None
    for w in windows:
        sim.reset(w["scenario"], seed=w["seed"], start=w["start"], max_steps=w["max_steps"], stress=w["stress"])
        for goal, _rel in sim.change_candidates(safe_rho=safe_rho, value=value):
            candidates.setdefault(tuple(np.round(goal, 4)), goal)
        if start_goal is None:
            start_goal = sim.current_goal(value)

    def mean_score(goal):
        return float(np.mean([play_fixed_goal(sim, w, goal, reference) for w in windows]))

    base = mean_score(start_goal)
    scored = sorted(((mean_score(g), g) for g in candidates.values()), key=lambda sg: -sg[0])
    report = {"windows": len(windows), "candidates": len(scored), "rule_alone": round(base, 3),
              "best": round(scored[0][0], 3) if scored else None}
    log(f"consistent demonstrator: {len(scored)} candidate goals on {len(windows)} training windows; "
        f"rule alone {base:.2f}, best {report['best']}")
    if not scored or scored[0][0] <= base:
        return None, report
    goal = [float(v) for v in scored[0][1]]
    report["bus2"] = [i for i, v in enumerate(goal) if v > 0]
    return goal, report
