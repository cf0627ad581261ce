#!/usr/bin/env bash
# Reproduces the millirobot paper on the simulator: Fig. 2b sweeps, the learning runs with and
# without the transferred prior (SEEDS per robot, 10 by default; the paper ran three), the
# rough-surface adaptation, then the report (Table I, Table II, P_LR and its gain with 95 %
# intervals, Fig. 2b, Fig. 7, learning curves, GP projections). The learning runs are then
# repeated with the other reading of the paper's signal-variance rule (sigma_f = L / 2 =
# 1.85 mm, i.e. variance 3.4225 mm^2, into results/millirobot-sigma-f), and the calibration
# and reproduction tables of docs/millirobot.md are regenerated.
#   bash recipes/millirobot/reproduce.sh            # from the repository root
#   SEEDS=3 bash recipes/millirobot/reproduce.sh    # the paper's three runs per robot
# Runs already complete are left alone, interrupted ones resumed.
set -euo pipefail
cd "$(dirname "$0")/../.."
gaitctl() { python -m gaitctl "$@"; }
SEEDS=${SEEDS:-10}

for robot in 1 2 3; do
  gaitctl run "recipes/millirobot/freq_sweep_robot$robot.yaml" --resume --quiet
done
gaitctl run recipes/millirobot/prior_generation.yaml --resume --quiet
for robot in 1 2 3; do
  for seed in $(seq 1 "$SEEDS"); do
    gaitctl run "recipes/millirobot/no_prior_robot$robot.yaml" --seed "$seed" --resume --quiet
    gaitctl run "recipes/millirobot/prior_robot$robot.yaml" --seed "$seed" --resume --quiet
  done
done
gaitctl run recipes/millirobot/rough_robot1.yaml --resume --quiet
gaitctl report results/millirobot --format md --out results/millirobot/report

# the same learning runs with sigma_f = 1.85 mm (the sweeps and the prior generation are shared)
for robot in 1 2 3; do
  for seed in $(seq 1 "$SEEDS"); do
    for kind in no_prior prior; do
      gaitctl run "recipes/millirobot/${kind}_robot$robot.yaml" --seed "$seed" --resume --quiet \
        --set optimiser.signal_variance=3.4225 \
        --output "results/millirobot-sigma-f/${kind//_/-}/robot$robot/seed-$seed"
    done
  done
done
gaitctl report results/millirobot-sigma-f --format md --out results/millirobot-sigma-f/report
python recipes/millirobot/update_docs.py
