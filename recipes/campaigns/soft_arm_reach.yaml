# The soft arm's dynamic reaching (Section V-D, recipes/soft_arm/reach.yaml) at the paper's three
# points (reach_point 1-3: the static pattern turned by 120 deg each), 22 bootstrapping
# iterations, six seeds each, with the data-support term of reach.yaml (a trust region around
# the models' data, not in the paper; it gives a one-point target a well-posed optimum).
# soft_arm_reach_eq9.yaml runs the same points with the paper's plain eq. 9.
# 18 runs, 396 iterations, two at a time (an iteration's time: benchmarks/README.md, "Soft arm").
#   python -m gaitctl campaign run recipes/campaigns/soft_arm_reach.yaml --workers 2
name: soft-arm-reach
description: dynamic reaching at three points with the trust-region support term
root: results/soft_arm
problems:
  - {recipe: recipes/soft_arm/reach.yaml, name: reach-1, set: {robot.reach_point: 1}}
  - {recipe: recipes/soft_arm/reach.yaml, name: reach-2, set: {robot.reach_point: 2}}
  - {recipe: recipes/soft_arm/reach.yaml, name: reach-3, set: {robot.reach_point: 3}}
optimisers:
  - {kind: cpg_bootstrap, name: support, support: trust_region, support_weight: 1.0}   # as reach.yaml
seeds: {start: 1, count: 6}
