# The soft arm's double-loop experiment (recipes/soft_arm/trajectory.yaml), its six seeded runs
# of ten bootstrapping iterations, two at a time: about 15 minutes on two idle cores.
#   python -m gaitctl campaign run recipes/campaigns/soft_arm_trajectory.yaml --workers 2
# The runs land beside the reaching runs, so `gaitctl report results/soft_arm` reads them all.
name: soft-arm-trajectory
description: six seeds of CPG-phase bootstrapping on the simulated soft arm's double loop
root: results/soft_arm
problems:
  - {recipe: recipes/soft_arm/trajectory.yaml, name: trajectory}
optimisers:
  - {kind: cpg_bootstrap, strategy: select-last-three}   # the full-size defaults, as the recipe's
seeds: {start: 1, count: 6}
