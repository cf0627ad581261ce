#!/usr/bin/env bash
# Reproduces the soft arm paper on the simulator, six seeds per task:
#   the double loop with the bootstrapped MLP ensemble and its baselines (pooled MLP, per-phase
#     ridge ensemble, pooled ridge, one-shot MLP, RNN ensemble): 36 runs of 10 iterations
#   dynamic reaching at the three reach points, with the data-support term and with plain eq. 9:
#     36 runs of 22 iterations
#   the reaching run whose ensemble the reuse set-ups read (reach.yaml, seed 1): 22 iterations
#   the three reuse set-ups: 18 runs of 3 iterations
#   the off-centre loop and the figure-eight: 12 runs of 10 iterations
# then the report (the tables per task, Fig. 2-7 and the variants side by side).
#   bash recipes/soft_arm/reproduce.sh            # from the repository root
# About 8 s per iteration on an idle 2-core machine (benchmarks/README.md), two runs at a time:
# some 1,350 iterations, about an hour and a half. Runs already complete are left alone,
# interrupted ones resumed: run it again after a stop.
set -euo pipefail
cd "$(dirname "$0")/../.."
gaitctl() { python -m gaitctl "$@"; }

for campaign in trajectory reach reuse tasks; do   # the reuse campaign makes its reaching run first
  gaitctl campaign run "recipes/campaigns/soft_arm_${campaign}.yaml" --workers 2 --quiet
done
gaitctl report results/soft_arm --format md --out results/soft_arm/report
report=results/soft_arm/report
for figure in fig2_double_loop fig3_double_loop fig4_double_loop fig6_double_loop; do   # the figures docs/soft_arm.md shows
  cp "$report/soft_arm_${figure}_select-last-three.png" "docs/soft_arm_${figure}.png"
done
cp "$report/soft_arm_fig3_reach-1_select-last-three.png" docs/soft_arm_fig3_reach.png
cp "$report/soft_arm_variants_double_loop_select-last-three.png" docs/soft_arm_variants_double_loop.png
cp "$report/soft_arm_fig5_reach.png" "$report/soft_arm_fig7_reuse.png" docs/
