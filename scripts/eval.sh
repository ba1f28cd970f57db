#!/usr/bin/env bash
# The main job. Without arguments: the competition agent, the SMAAC policy alone and the
# baselines on the one real competition scenario of the bundled default environment (WCCI 2020,
# Scenario_april_000, whole, as Grid2Op plays it with seeds 0-9), scored with the L2RPN 2020
# score; the tables and one plain sentence per agent are printed, and the report, traces, plot
# and grid pictures are written under runs/first-run.
# With arguments: grid-eval with them, e.g. `./scripts/eval.sh --episodes 10`.
set -euo pipefail
cd "$(dirname "$0")/.."
# a plain assignment, so that a failed set-up (pipefail) stops the run; `export X=$(...)` would hide it
ORT=$(./scripts/setup.sh | tail -n 1)
export ORT_DYLIB_PATH="$PWD/$ORT"
# GRID_EVAL: a grid-eval already built (the test command checks the README's table with its own)
grid_eval() {
    if [ -n "${GRID_EVAL:-}" ]; then "$GRID_EVAL" "$@"; else cargo run --release --locked -q -p grid-eval -- "$@"; fi
}
if [ $# -gt 0 ]; then
    grid_eval "$@"
    exit
fi
out=runs/first-run
rm -rf "$out"
mkdir -p "$out"
grid_eval compare --env data/l2rpn_wcci_2020 \
    --scenarios Scenario_april_000 --episodes 10 --seed 0 \
    --agents competition,smaac,greedy,reconnect,do-nothing --jobs 2 --quiet \
    --report "$out/report.json" --trace-dir "$out/traces" --plot "$out/plot.png" \
    --plot-grid game-over --plot-grid-dir "$out/grids"
cat <<EOF

The score of an episode (L2RPN 2020, as Grid2Op's ScoreL2RPN2020): the episode's cost (the losses of
every step played, and the load of every step not played after a game over, at the highest marginal
cost) placed on a scale where -100 is the grid lost at the first step, 0 is do-nothing's cost, 80 the
cost of the reconnection rule (without overflow trips) and 100 no cost at all.

Written:
  $out/report.json    every episode of every agent (score, steps, actions, decision time)
  $out/traces/<agent>/ one JSON line per step (action, rho, topology, the agent's reason)
  $out/plot.png       max rho per step (dots: the agent acted, crosses: game over) and survival
  $out/grids/         the grid of every lost episode, drawn at the state its fatal step was played from
These ten seeds are the validation set the agents' settings were chosen on. Next, the held-out check:
the 24 test weeks of the whole year, which no training week overlaps in time:
  ./scripts/eval.sh compare --env data/l2rpn_wcci_2020_year --split test --agents competition,smaac,reconnect,do-nothing --jobs 2
EOF
