# The soft arm's reuse (Section V-E, Fig. 7): three manually set targets (recipes/soft_arm/reuse.yaml,
# reuse_2.yaml, reuse_3.yaml), each reached from the ensemble of one reaching run
# (reach.yaml, seed 1, made first if it is not there) with select-competent-three; three
# iterations (beta = 0, then two synthesised gaits), six seeds each, with the trust-region
# support term (as the recipes and soft_arm_reach.yaml) and with the paper's eq. 9 alone:
# 36 runs, 108 iterations, two at a time after the 22-iteration reaching run
# (an iteration's time: benchmarks/README.md, "Soft arm").
#   python -m gaitctl campaign run recipes/campaigns/soft_arm_reuse.yaml --workers 2
name: soft-arm-reuse
description: three reuse set-ups of one reaching run's ensemble, with and without the support term
root: results/soft_arm
problems:
  - {recipe: recipes/soft_arm/reuse.yaml, name: reuse-1}
  - {recipe: recipes/soft_arm/reuse_2.yaml, name: reuse-2}
  - {recipe: recipes/soft_arm/reuse_3.yaml, name: reuse-3}
optimisers:
  - kind: cpg_bootstrap
    name: support   # as the recipes
    strategy: select-competent-three
    ensemble: {run: results/soft_arm_reach/seed-1, recipe: recipes/soft_arm/reach.yaml}
    support: trust_region
    support_weight: 1.0
  - kind: cpg_bootstrap
    name: eq9       # the paper's loss alone
    strategy: select-competent-three
    ensemble: {run: results/soft_arm_reach/seed-1, recipe: recipes/soft_arm/reach.yaml}
seeds: {start: 1, count: 6}
