"""Export a checkpoint to a model folder: policy.onnx (opset 17, dynamo=False, one file),
model.json, parity.json (recorded inputs with the PyTorch outputs)."""
import json
import pathlib

import numpy as np
import torch

import gridagent_py

from .data import split_of, to_state
from .loop import git_commit
from .sac import SMAAC


def parity_inputs(env_dir, meta, split, count=4):
    """States met on the validation episodes (do-nothing goals), for the parity check."""
    sim = gridagent_py.SmaacSim(env_dir, json.dumps(meta))
    n, f, g = sim.shapes
    out = []
    ep = {"seed": 0, "stress": 1.0} | split["valid"][0]
    s = to_state(sim.reset(ep["scenario"], seed=ep["seed"], start=ep["start"], max_steps=ep["max_steps"], stress=ep["stress"]), n, f)
    rng = np.random.default_rng(0)
    while len(out) < count:
        out.append(s)
        raw, *_rest = sim.advance(rng.uniform(-1, 1, g).astype(np.float32).tolist())
        done = _rest[1]
        if done or raw is None:
            break
        s = to_state(raw, n, f)
    return out


def export(checkpoint, env_dir, out_dir, extra_provenance=None):
    """A SAC checkpoint (python -m train) to a model folder."""
    ck = torch.load(checkpoint, map_location="cpu", weights_only=False)
    meta = ck["meta"]
    n, f, g = gridagent_py.SmaacSim(env_dir, json.dumps(meta)).shapes
    agent = SMAAC(n, f, g, ck["cfg"], torch.device("cpu"))
    agent.load_state_dict(ck["agent"])
    counters = ck.get("counters", {})
    provenance = {"trainer": "train/ (PyTorch SMAAC, python -m train)", "updates": int(ck.get("updates", agent.updates)),
                  "env_steps": int(ck.get("env_steps", counters.get("env_steps", 0))), "seed": int(ck.get("seed", 0)),
                  "notes": json.dumps({"cfg": ck["cfg"], "valid_score": ck.get("valid_score"), "valid_survival": ck.get("valid_survival")})}
    # best.pt carries its counts; a resumable checkpoint.pt keeps them in the agent and counters
    return export_policy(agent.policy(), meta, env_dir, out_dir, provenance | (extra_provenance or {}))


def export_policy(policy, meta, env_dir, out_dir, provenance):
    """Any module (features, adjacency, topology) -> goal to policy.onnx, with parity.json and
    model.json (`meta` with `provenance`, the commit added)."""
    policy = policy.eval()
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    states = parity_inputs(env_dir, meta, split_of(env_dir))
    x, a, t = (torch.from_numpy(v).unsqueeze(0) for v in states[0])
    torch.onnx.export(policy, (x, a, t), str(out / "policy.onnx"), input_names=["features", "adjacency", "topology"],
                      output_names=["goal"], opset_version=17, dynamo=False)
    cases = []
    with torch.no_grad():
        for s in states:
            xi, ai, ti = (torch.from_numpy(v).unsqueeze(0) for v in s)
            goal = policy(xi, ai, ti).squeeze(0).numpy()
            cases.append({"features": s[0].ravel().tolist(), "adjacency": s[1].ravel().tolist(), "topology": s[2].ravel().tolist(),
                          "goal": goal.tolist()})
    (out / "parity.json").write_text(json.dumps({"tolerance": 1e-4, "cases": cases}))
    meta = dict(meta)
    meta["provenance"] = {"trainer": provenance.get("trainer"), "commit": git_commit()} | provenance
    (out / "model.json").write_text(json.dumps(meta, indent=2))
    return out
