#!/usr/bin/env bash
# Bayesian optimisation beside its peers, and the fitted mode one choice at a time: the
# campaigns of docs/campaign.md, docs/bayesian.md and docs/peers.md (and the design-size studies
# on seeds 11-30, the kernel and start-up study on seeds 1-30), their reports, the figures in
# docs/ and the docs' generated sections.
set -euo pipefail
cd "$(dirname "$0")/../.."
python -m pip install -q -e '.[optuna,skopt]'
for campaign in bo_peers bo_ablations bo_design_size bo_hartmann6_at_20 bo_startup; do
    python -m gaitctl campaign run "recipes/campaigns/$campaign.yaml"
    python -m gaitctl campaign report "results/campaigns/$campaign" --at 20,50 --out "results/campaigns/$campaign/report"
done
# the figures (best so far over all 50 evaluations), then docs/campaign.md's table, the figures
# copied beside it and the reproduction's witness
python -m gaitctl campaign report results/campaigns/bo_peers --out results/campaigns/bo_peers/figures >/dev/null
python recipes/campaigns/update_docs.py
