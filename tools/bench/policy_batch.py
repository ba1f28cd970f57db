"""The committed policies' cost per observation at batch sizes 1, 4, 16 and 64, in ONNX Runtime
on one thread (what the server's batching queue gains per grid). The inputs are each model's
first parity.json case, repeated.

    .venv/bin/python tools/bench/policy_batch.py [models/<env> ...]
"""
import json
import pathlib
import sys
import time

import numpy as np
import onnxruntime as ort

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from train.export import parity_feeds  # noqa: E402


def bench(model_dir, sizes=(1, 4, 16, 64)):
    parity = json.loads((model_dir / "parity.json").read_text())
    n = len(parity["cases"][0]["topology"])
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(str(model_dir / "policy.onnx"), opts, providers=["CPUExecutionProvider"])
    one = parity_feeds(parity["cases"][:1], n)
    out = {}
    for b in sizes:
        feeds = {k: np.repeat(v, b, 0) for k, v in one.items()}
        for _ in range(10):
            sess.run(None, feeds)
        calls = max(20, 400 // b)
        t = time.perf_counter()
        for _ in range(calls):
            sess.run(None, feeds)
        out[b] = (time.perf_counter() - t) / calls / b * 1e3
    return out


def main():
    dirs = [pathlib.Path(d) for d in sys.argv[1:]] or sorted(p.parent for p in (ROOT / "models").glob("*/policy.onnx"))
    print("model | " + " | ".join(f"batch {b}: ms per observation" for b in (1, 4, 16, 64)))
    for d in dirs:
        r = bench(d)
        print(f"{d.name} | " + " | ".join(f"{r[b]:.3f}" for b in r))


if __name__ == "__main__":
    main()
