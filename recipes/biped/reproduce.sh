#!/usr/bin/env bash
# Reproduces the biped paper on the simulator's 3-D model: learning from w = 0 on flat ground with 10 seeds
# (Fig. 2, the acceptance table), the hand-designed law and w = 0 under the same resets and
# seeds, the terrain change, the learned policy frozen, then the report (Fig. 2-5, the
# return-map eigenvalue table and the tables of the other runs) that docs/biped.md shows, written
# into its generated section by recipes/biped/update_docs.py, and the contact under the controllers
# of these runs (recipes/biped/contact_study.py).
#   bash recipes/biped/reproduce.sh            # from the repository root
# Runs already complete are left alone, interrupted ones resumed. The learner's sigma and eta_w
# were chosen on other seeds by recipes/campaigns/biped_rates.yaml (python recipes/biped/rates.py).
set -euo pipefail
cd "$(dirname "$0")/../.."
gaitctl() { python -m gaitctl "$@"; }
python -m pip install -q -e '.[biped]'   # MuJoCo: the 3-D model

for seed in 1 2 3 4 5 6 7 8 9 10; do
  for recipe in flat feedback passive; do
    gaitctl run "recipes/biped/$recipe.yaml" --seed "$seed" --resume --quiet
  done
done
gaitctl run recipes/biped/terrain.yaml --resume --quiet
gaitctl run recipes/biped/evaluate.yaml --resume --quiet
mkdir -p results/biped/report
gaitctl report results/biped/flat results/biped/feedback results/biped/passive results/biped/terrain \
  results/biped/evaluate --format md --out results/biped/report > results/biped/report/summary.md
for figure in results/biped/report/biped_fig*.png; do   # the figures docs/biped.md shows
  cp "$figure" docs/
done
# The same three recipes on the frontal-plane model, the fast one (robot.model: frontal), for
# docs/biped.md's section beside the 3-D model's
for seed in 1 2 3 4 5 6 7 8 9 10; do
  for recipe in flat feedback passive; do
    gaitctl run "recipes/biped/$recipe.yaml" --seed "$seed" --set robot.model=frontal \
      --output "results/biped/frontal/$recipe/seed-$seed" --resume --quiet
  done
done
mkdir -p results/biped/frontal/report
gaitctl report results/biped/frontal/flat results/biped/frontal/feedback results/biped/frontal/passive --format md \
  --out results/biped/frontal/report > results/biped/frontal/report/summary.md
python recipes/biped/update_docs.py   # the report's tables into docs/biped.md, with their witness
python recipes/biped/contact_study.py   # the contact under the controllers of these runs, with its witness
