# The soft arm's dynamic reaching (Section V-D, recipes/soft_arm/reach.yaml) at the paper's three
# points (reach_point 1-3: the static pattern turned by 120 deg each), 22 bootstrapping
# iterations, six seeds each, with the paper's plain eq. 9 (no support term): beside
# soft_arm_reach.yaml, what the support term changes.
# 18 runs, 396 iterations, two at a time (an iteration's time: benchmarks/README.md, "Soft arm").
#   python -m gaitctl campaign run recipes/campaigns/soft_arm_reach_eq9.yaml --workers 2
name: soft-arm-reach-eq9
description: dynamic reaching at three points with the paper's eq. 9 alone
root: results/soft_arm
problems:
  - {recipe: recipes/soft_arm/reach.yaml, name: reach-1, set: {robot.reach_point: 1}}
  - {recipe: recipes/soft_arm/reach.yaml, name: reach-2, set: {robot.reach_point: 2}}
  - {recipe: recipes/soft_arm/reach.yaml, name: reach-3, set: {robot.reach_point: 3}}
optimisers:
  - {kind: cpg_bootstrap, name: eq9}   # the paper's loss alone
seeds: {start: 1, count: 6}
