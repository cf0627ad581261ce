# How many design points the fitted mode of `bayesian` starts with, on seeds other than the
# campaigns' (11-30), so that a choice made from it is not a choice by the seeds the campaigns
# report (docs/bayesian.md). Ten is the default; fifty evaluations, read after 20 and after 50.
#   python -m gaitctl campaign run recipes/campaigns/bo_design_size.yaml
#   python -m gaitctl campaign report results/campaigns/bo_design_size --at 20,50
name: bo_design_size
description: the fitted mode's initial design size, on seeds 11-30
problems:
  - {recipe: recipes/functions/branin.yaml, set: {confirm.repeats: 0}}
  - {recipe: recipes/functions/hartmann6.yaml, set: {confirm.repeats: 0}}
  - {recipe: recipes/functions/hartmann6_noisy.yaml, set: {confirm.repeats: 0, measure.repeats: 1}}
  - {recipe: recipes/millirobot/no_prior_robot2.yaml, name: millirobot-robot2, set: {confirm.repeats: 0}}
optimisers:
  - {kind: bayesian, name: d10}                       # the default
  - {kind: bayesian, name: d7, initial_design: 7}
  - {kind: bayesian, name: d5, initial_design: 5}
seeds: {start: 11, count: 20}
evaluations: 50
