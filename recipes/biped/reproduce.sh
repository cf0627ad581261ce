#!/usr/bin/env bash
# Reproduces the biped paper on the simulator: learning from w = 0 on flat ground with 10 seeds
# (Fig. 2, the acceptance table), the terrain change, the hand-designed baseline, the learned
# policy frozen, then the report (Fig. 2-5, the return-map eigenvalue table).
#   bash recipes/biped/reproduce.sh            # from the repository root
# Runs already complete are left alone, interrupted ones resumed.
set -euo pipefail
cd "$(dirname "$0")/../.."
gaitctl() { python -m gaitctl "$@"; }

for seed in 1 2 3 4 5 6 7 8 9 10; do
  gaitctl run recipes/biped/flat.yaml --seed "$seed" --resume --quiet
done
gaitctl run recipes/biped/terrain.yaml --resume --quiet
gaitctl run recipes/biped/feedback.yaml --resume --quiet
gaitctl run recipes/biped/evaluate.yaml --resume --quiet
gaitctl report results/biped/flat --format md --out results/biped/report
