# The soft arm's targets beyond two centred circles (not in the paper): an off-centre loop and a
# figure-eight (recipes/soft_arm/off_centre_loop.yaml, figure_eight.yaml), the paper's method,
# ten bootstrapping iterations, six seeds each: 12 runs, 120 iterations, two at a time
# (an iteration's time: benchmarks/README.md, "Soft arm").
#   python -m gaitctl campaign run recipes/campaigns/soft_arm_tasks.yaml --workers 2
name: soft-arm-tasks
description: an off-centre loop and a figure-eight on the simulated soft arm
root: results/soft_arm
problems:
  - {recipe: recipes/soft_arm/off_centre_loop.yaml, name: off_centre_loop}
  - {recipe: recipes/soft_arm/figure_eight.yaml, name: figure_eight}
optimisers:
  - {kind: cpg_bootstrap, strategy: select-last-three}
seeds: {start: 1, count: 6}
