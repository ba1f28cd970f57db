#!/usr/bin/env python3
"""A small ONNX policy with the real input/output contract, for the agent tests (CI needs
no torch): goal = tanh(W · [mean over features per node ; degree ; topology] + b), with a batch axis.

Writes agent/tests/fixtures/test_policy_<env>/{policy.onnx, model.json, parity.json}.
Needs `onnx`, `onnxruntime` and the gridagent_py bindings (for model.json).

    .venv/bin/python tools/make_test_policy.py
"""
import json
import pathlib

import gridagent_py
import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

ROOT = pathlib.Path(__file__).resolve().parents[1]
ENVS = {"rte_case5_example": 2, "l2rpn_case14_sandbox": 4, "l2rpn_wcci_2020": 5}


def build(n, f, g, seed):
    rng = np.random.default_rng(seed)
    w = (rng.normal(0, 1.0, (3 * n, g)) / np.sqrt(3 * n) * 4.0).astype(np.float32)
    b = rng.normal(0, 0.2, (g,)).astype(np.float32)
    nodes = [
        helper.make_node("ReduceMean", ["features"], ["fmean"], axes=[2], keepdims=0),   # [1, N] (opset 17: axes attribute)
        helper.make_node("ReduceSum", ["adjacency", "axes2"], ["deg"], keepdims=0),     # [1, N]
        helper.make_node("Mul", ["deg", "scale"], ["deg_s"]),
        helper.make_node("Concat", ["fmean", "deg_s", "topology"], ["h"], axis=1),     # [1, 3N]
        helper.make_node("MatMul", ["h", "W"], ["z0"]),
        helper.make_node("Add", ["z0", "b"], ["z"]),
        helper.make_node("Tanh", ["z"], ["goal"]),
    ]
    inits = [numpy_helper.from_array(w, "W"), numpy_helper.from_array(b, "b"),
             numpy_helper.from_array(np.array([2], np.int64), "axes2"), numpy_helper.from_array(np.array(0.1, np.float32), "scale")]
    graph = helper.make_graph(nodes, "test_policy",
                              [helper.make_tensor_value_info("features", TensorProto.FLOAT, ["batch", n, f]),
                               helper.make_tensor_value_info("adjacency", TensorProto.FLOAT, ["batch", n, n]),
                               helper.make_tensor_value_info("topology", TensorProto.FLOAT, ["batch", n])],
                              [helper.make_tensor_value_info("goal", TensorProto.FLOAT, ["batch", g])], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="tools/make_test_policy.py")
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model


def main():
    import onnxruntime as ort
    for name, mask in ENVS.items():
        env_dir = ROOT / "data" / name
        n = gridagent_py.Env(str(env_dir)).dim_topo
        meta = json.loads(gridagent_py.default_meta(str(env_dir), [0.0] * n, [100.0] * n, mask))
        meta["provenance"] = {"trainer": "tools/make_test_policy.py (fixed random weights, not trained)", "commit": "", "updates": 0,
                              "env_steps": 0, "seed": 7, "notes": "test fixture with the real input/output contract"}
        f = meta["features"]["history"] * 5
        g = meta["goal"]["dim"]
        out = ROOT / "agent" / "tests" / "fixtures" / f"test_policy_{name}"
        out.mkdir(parents=True, exist_ok=True)
        model = build(n, f, g, seed=7)
        onnx.save(model, out / "policy.onnx")
        (out / "model.json").write_text(json.dumps(meta, indent=2))
        # parity: onnxruntime outputs on a few random inputs
        sess = ort.InferenceSession(str(out / "policy.onnx"))
        rng = np.random.default_rng(1)
        cases = []
        for _ in range(2):
            x = rng.normal(0, 1, (1, n, f)).astype(np.float32)
            a = (rng.random((1, n, n)) > 0.9).astype(np.float32)
            t = rng.integers(-1, 2, (1, n)).astype(np.float32)
            goal = sess.run(["goal"], {"features": x, "adjacency": a, "topology": t})[0]
            cases.append({"features": x.ravel().tolist(), "adjacency": a.ravel().tolist(), "topology": t.ravel().tolist(), "goal": goal.ravel().tolist()})
        (out / "parity.json").write_text(json.dumps({"tolerance": 1e-5, "cases": cases}))
        print(f"{out.relative_to(ROOT)}: N={n}, F={f}, goal={g}, {(out / 'policy.onnx').stat().st_size} bytes")


if __name__ == "__main__":
    main()
