#!/usr/bin/env bash
# Reproduces the soft arm paper on the simulator (the nonlinear session plant), six seeds per task:
#   the double loop with the bootstrapped MLP ensemble and its baselines (pooled MLP, per-phase
#     ridge ensemble, pooled ridge, one-shot MLP, RNN ensemble): 36 runs of 10 iterations
#   dynamic reaching at the three reach points with the trust-region support term: 18 runs of 22
#   the reaching run whose ensemble the reuse set-ups read (reach.yaml, seed 1): 22 iterations
#   the three reuse set-ups, with the trust-region term and with eq. 9 alone: 36 runs of 3 iterations
#   the off-centre loop and the figure-eight: 12 runs of 10 iterations
#   the three reach points with the paper's eq. 9 alone: 18 runs of 22 iterations
# then docs/soft_arm.md's generated sections and figures (update_docs.py draws the report into
# results/soft_arm/report; `gaitctl report results/soft_arm` prints it).
#   bash recipes/soft_arm/reproduce.sh            # from the repository root
# Two runs at a time, some 1,400 iterations (an iteration's time: benchmarks/README.md,
# "Soft arm"). Runs already complete are left alone, interrupted ones resumed: run it again
# after a stop.
set -euo pipefail
cd "$(dirname "$0")/../.."
gaitctl() { python -m gaitctl "$@"; }

for campaign in trajectory reach reuse tasks reach_eq9; do   # the reuse campaign makes its reaching run first
  gaitctl campaign run "recipes/campaigns/soft_arm_${campaign}.yaml" --workers 2 --quiet
done
python recipes/soft_arm/update_docs.py
