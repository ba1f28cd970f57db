#!/usr/bin/env bash
# The scenario generator's own environment (.venv-c2g): chronix2grid 1.2.0.post1 with pypsa 0.23
# (pypsa 1.x, which chronix2grid pulls, has no `lopf`), Grid2Op 1.12.6 and LightSim2Grid 1.2.0
# for the full-grid power flow (numpy and pandas pinned: same seeds, same numbers), and the CBC solver for the dispatch (Debian's coinor-cbc).
# Prints the interpreter to run tools/scenarios/generate.py with.
set -euo pipefail
cd "$(dirname "$0")/../.."
if ! command -v cbc >/dev/null; then
    echo "setup: installing coinor-cbc (apt-get)" >&2
    apt-get update -q >&2 && apt-get install -y -q coinor-cbc >&2
fi
if [ ! -x .venv-c2g/bin/python ]; then
    "${PYTHON:-python3}" -m venv .venv-c2g
fi
if ! .venv-c2g/bin/python -c "import chronix2grid, grid2op, lightsim2grid, pypsa; assert pypsa.__version__ == '0.23.0'" 2>/dev/null; then
    echo "setup: installing chronix2grid, grid2op, lightsim2grid, pypsa 0.23.0 into .venv-c2g" >&2
    .venv-c2g/bin/pip install -q --disable-pip-version-check chronix2grid==1.2.0.post1 grid2op==1.12.6 lightsim2grid==1.2.0 numpy==2.4.6 pandas==2.3.3 >&2
    .venv-c2g/bin/pip install -q --disable-pip-version-check pypsa==0.23.0 >&2
    .venv-c2g/bin/pip check >&2
fi
echo .venv-c2g/bin/python
