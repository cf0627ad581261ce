#!/usr/bin/env bash
# Reproduces the soft arm paper on the simulator: the double-loop experiment (six runs of ten
# bootstrapping iterations), dynamic reaching beyond the static reach (22 iterations), reuse of
# that ensemble for a new point, then the report (Fig. 2, 3, 4, 6 and the summary table).
#   bash recipes/soft_arm/reproduce.sh            # from the repository root
# About 7-8 s per iteration on an idle 2-core machine (benchmarks/README.md), some 90
# iterations in all: about 10 minutes, the six double-loop runs two at a time. Runs already complete are left alone, interrupted ones resumed.
set -euo pipefail
cd "$(dirname "$0")/../.."
gaitctl() { python -m gaitctl "$@"; }

gaitctl campaign run recipes/campaigns/soft_arm_trajectory.yaml --quiet   # the six seeds, one per core
gaitctl run recipes/soft_arm/reach.yaml --resume --quiet
gaitctl run recipes/soft_arm/reuse.yaml --resume --quiet
gaitctl report results/soft_arm --format md --out results/soft_arm/report
for figure in fig2_double_loop fig3_double_loop fig4_double_loop fig6_double_loop fig3_reach; do   # the figures docs/soft_arm.md shows
  cp "results/soft_arm/report/soft_arm_${figure}_select-last-three.png" "docs/soft_arm_${figure}.png"
done
