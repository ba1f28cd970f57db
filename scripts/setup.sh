#!/usr/bin/env bash
# Set-up on a fresh machine (Rust toolchain + Python 3.11 with pip): a virtual environment in
# .venv with ONNX Runtime (for the ort crate) and Grid2Op + LightSim2Grid (reference tests,
# Python client). `--train` adds PyTorch + onnx (model export), Ray (scale-out) and builds the Python bindings (gridagent_py).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PY" -m venv .venv
fi
# every version pinned (scripts/constraints.txt), so that a fresh machine builds what CI checked
pip_install() { .venv/bin/python -m pip install -q --disable-pip-version-check -c scripts/constraints.txt "$@"; }
if ! .venv/bin/python -c "import onnxruntime, grid2op, lightsim2grid" 2>/dev/null; then
    echo "setup: installing onnxruntime, grid2op, lightsim2grid into .venv" >&2
    pip_install onnxruntime grid2op lightsim2grid numpy
fi
if [ "${1:-}" = "--train" ]; then
    if ! .venv/bin/python -c "import torch, onnx, maturin, tqdm, matplotlib, ray, tree, gymnasium, stable_baselines3" 2>/dev/null; then
        echo "setup: installing torch, onnx, maturin, tqdm, matplotlib, ray[rllib], gymnasium, stable-baselines3 into .venv" >&2
        # onnx: torch.onnx.export (TorchScript exporter) imports it to write the file;
        # ray: python -m train.ray_eval and python -m train --ray, its rllib extra python -m train.rllib_ppo;
        # gymnasium and stable-baselines3: gridagent_py.gym and its tests
        pip_install torch onnx maturin tqdm matplotlib "ray[rllib]" gymnasium stable-baselines3
    fi
    # one wheel (abi3: any CPython >= 3.11), installed here and reused by scripts/test.sh's
    # clean-venv package check, so the bindings are compiled once
    echo "setup: building the Python bindings (train/rust -> target/wheels/gridagent_py-*.whl, installed into .venv)" >&2
    rm -f target/wheels/gridagent_py-*.whl
    (cd train && VIRTUAL_ENV="$PWD/../.venv" ../.venv/bin/maturin build --release -q -i ../.venv/bin/python -o ../target/wheels)
    pip_install --force-reinstall --no-deps target/wheels/gridagent_py-*.whl
fi
ORT=$(ls .venv/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so* 2>/dev/null | head -n 1)
if [ -z "$ORT" ]; then
    echo "setup: libonnxruntime.so not found in .venv" >&2
    exit 1
fi
echo "$ORT"
