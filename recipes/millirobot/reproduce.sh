#!/usr/bin/env bash
# Reproduces the millirobot paper on the simulator: Fig. 2b sweeps, the learning runs with and
# without the transferred prior (three per robot), the rough-surface adaptation, then the
# report (Table I, Table II, P_LR and Fig. 7, learning curves, GP projections).
#   bash recipes/millirobot/reproduce.sh            # from the repository root
# Runs already complete are left alone, interrupted ones resumed.
set -euo pipefail
cd "$(dirname "$0")/../.."
gaitctl() { python -m gaitctl "$@"; }

for robot in 1 2 3; do
  gaitctl run "recipes/millirobot/freq_sweep_robot$robot.yaml" --resume --quiet
done
gaitctl run recipes/millirobot/prior_generation.yaml --resume --quiet
for robot in 1 2 3; do
  for seed in 1 2 3; do
    gaitctl run "recipes/millirobot/no_prior_robot$robot.yaml" --seed "$seed" --resume --quiet
    gaitctl run "recipes/millirobot/prior_robot$robot.yaml" --seed "$seed" --resume --quiet
  done
done
gaitctl run recipes/millirobot/rough_robot1.yaml --resume --quiet
gaitctl report results/millirobot --format md --out results/millirobot/report
